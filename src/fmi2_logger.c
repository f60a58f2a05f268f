/* The logger callback the importer hands to FMUs. FMI 2.0 declares it variadic: the message
 * is a printf format and its arguments follow. Stable Rust cannot define a C-variadic
 * function, so this formats the message and passes the text to derating_log_text (Rust). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

void derating_log_text(void *env, const char *instance, int status, const char *category, const char *text);

void derating_fmi2_logger(void *env, const char *instance, int status, const char *category, const char *message, ...) {
    if (!message) {
        derating_log_text(env, instance, status, category, "");
        return;
    }
    char small[512];
    va_list args;
    va_start(args, message);
    int needed = vsnprintf(small, sizeof small, message, args);
    va_end(args);
    if (needed < 0) { /* not a valid format: the text as it came */
        derating_log_text(env, instance, status, category, message);
        return;
    }
    if ((size_t)needed < sizeof small) {
        derating_log_text(env, instance, status, category, small);
        return;
    }
    char *large = malloc((size_t)needed + 1);
    if (!large) { /* the truncated text rather than none */
        derating_log_text(env, instance, status, category, small);
        return;
    }
    va_start(args, message);
    vsnprintf(large, (size_t)needed + 1, message, args);
    va_end(args);
    derating_log_text(env, instance, status, category, large);
    free(large);
}
