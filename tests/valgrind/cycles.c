/* Drives the FMU library through whole life cycles, for valgrind's memcheck: every model
 * instantiated, initialised, stepped, its state saved, serialized, restored and freed, reset,
 * terminated and freed, through the FMI 2.0 functions and then through the FMI 3.0 ones (one
 * library exports both); in "reload" mode the library is also dlopen-ed and dlclose-d each
 * cycle, so anything a load leaves behind shows up as lost. FMI 3.0 gets the resources as a
 * path: the URI's part after "file://".
 *
 * usage: cycles (same|reload) LIBRARY CYCLES GUID RESOURCE_URI [GUID RESOURCE_URI ...]
 * Exit 0 when every call a valid life cycle makes returned fmi2OK. */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../fixtures/fmi2_types.h"

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                     fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*Setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*OneArg)(fmi2Component);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*StateOp)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*SizeOp)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*Serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*Deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);

static int failures = 0;

static void quiet_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                         fmi2String message, ...) {
    (void)env, (void)name, (void)status, (void)category, (void)message;
}

static void *symbol(void *library, const char *name) {
    void *f = dlsym(library, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(2);
    }
    return f;
}

static void expect_ok(fmi2Status status, const char *call) {
    if (status != fmi2OK) {
        fprintf(stderr, "%s returned %d\n", call, (int)status);
        failures++;
    }
}

static void life_cycle(void *library, const char *guid, const char *resources) {
    Instantiate instantiate = (Instantiate)symbol(library, "fmi2Instantiate");
    Setup setup = (Setup)symbol(library, "fmi2SetupExperiment");
    OneArg enter = (OneArg)symbol(library, "fmi2EnterInitializationMode");
    OneArg exit_init = (OneArg)symbol(library, "fmi2ExitInitializationMode");
    OneArg terminate = (OneArg)symbol(library, "fmi2Terminate");
    OneArg reset = (OneArg)symbol(library, "fmi2Reset");
    FreeInstance free_instance = (FreeInstance)symbol(library, "fmi2FreeInstance");
    DoStep do_step = (DoStep)symbol(library, "fmi2DoStep");
    GetReal get_real = (GetReal)symbol(library, "fmi2GetReal");
    StateOp get_state = (StateOp)symbol(library, "fmi2GetFMUstate");
    SetState set_state = (SetState)symbol(library, "fmi2SetFMUstate");
    StateOp free_state = (StateOp)symbol(library, "fmi2FreeFMUstate");
    SizeOp serialized_size = (SizeOp)symbol(library, "fmi2SerializedFMUstateSize");
    Serialize serialize = (Serialize)symbol(library, "fmi2SerializeFMUstate");
    Deserialize deserialize = (Deserialize)symbol(library, "fmi2DeSerializeFMUstate");

    fmi2CallbackFunctions callbacks = {quiet_logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("valgrind", fmi2CoSimulation, guid, resources, &callbacks, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate refused %s\n", guid);
        failures++;
        return;
    }
    for (int round = 0; round < 2; round++) {
        expect_ok(setup(c, 0, 0.0, 0.0, 1, 20.0), "fmi2SetupExperiment");
        expect_ok(enter(c), "fmi2EnterInitializationMode");
        expect_ok(exit_init(c), "fmi2ExitInitializationMode");
        double t = 0.0;
        for (int i = 0; i < 50; i++, t += 0.01) expect_ok(do_step(c, t, 0.01, 1), "fmi2DoStep");

        /* Every value reference up to 200, known or not: the unknown ones exercise the error
         * path (and its log message) as well. */
        for (fmi2ValueReference vr = 0; vr < 200; vr++) {
            double value;
            (void)get_real(c, &vr, 1, &value);
        }

        fmi2FMUstate state = NULL, restored = NULL;
        size_t size = 0;
        expect_ok(get_state(c, &state), "fmi2GetFMUstate");
        expect_ok(serialized_size(c, state, &size), "fmi2SerializedFMUstateSize");
        char *bytes = malloc(size);
        expect_ok(serialize(c, state, bytes, size), "fmi2SerializeFMUstate");
        expect_ok(deserialize(c, bytes, size, &restored), "fmi2DeSerializeFMUstate");
        free(bytes);
        for (int i = 0; i < 10; i++, t += 0.01) expect_ok(do_step(c, t, 0.01, 1), "fmi2DoStep");
        expect_ok(set_state(c, restored), "fmi2SetFMUstate");
        expect_ok(free_state(c, &restored), "fmi2FreeFMUstate");
        /* One state is left for fmi2FreeInstance to free. */
        (void)state;
        expect_ok(terminate(c), "fmi2Terminate");
        if (round == 0) expect_ok(reset(c), "fmi2Reset");
    }
    free_instance(c);
}

/* The FMI 3.0 types these calls need (fmi3PlatformTypes.h: fmi3Boolean is C's bool, one byte). */
typedef void *fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef unsigned char fmi3Boolean;
typedef int fmi3Status;
typedef void (*LogMessage3)(void *, fmi3Status, const char *, const char *);
typedef fmi3Instance (*Instantiate3)(const char *, const char *, const char *, fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                     fmi3Boolean, const fmi3ValueReference *, size_t, void *, LogMessage3, void *);
typedef fmi3Status (*EnterInit3)(fmi3Instance, fmi3Boolean, double, double, fmi3Boolean, double);
typedef fmi3Status (*OneArg3)(fmi3Instance);
typedef void (*FreeInstance3)(fmi3Instance);
typedef fmi3Status (*DoStep3)(fmi3Instance, double, double, fmi3Boolean, fmi3Boolean *, fmi3Boolean *, fmi3Boolean *,
                              double *);
typedef fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference *, size_t, double *, size_t);
typedef fmi3Status (*GetString3)(fmi3Instance, const fmi3ValueReference *, size_t, const char **, size_t);
typedef fmi3Status (*StateOp3)(fmi3Instance, void **);
typedef fmi3Status (*SetState3)(fmi3Instance, void *);
typedef fmi3Status (*SizeOp3)(fmi3Instance, void *, size_t *);
typedef fmi3Status (*Serialize3)(fmi3Instance, void *, unsigned char *, size_t);
typedef fmi3Status (*Deserialize3)(fmi3Instance, const unsigned char *, size_t, void **);

static void quiet_log_message(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env, (void)status, (void)category, (void)message;
}

static void life_cycle3(void *library, const char *token, const char *resource_uri) {
    Instantiate3 instantiate = (Instantiate3)symbol(library, "fmi3InstantiateCoSimulation");
    EnterInit3 enter = (EnterInit3)symbol(library, "fmi3EnterInitializationMode");
    OneArg3 exit_init = (OneArg3)symbol(library, "fmi3ExitInitializationMode");
    OneArg3 terminate = (OneArg3)symbol(library, "fmi3Terminate");
    OneArg3 reset = (OneArg3)symbol(library, "fmi3Reset");
    OneArg3 enter_event_mode = (OneArg3)symbol(library, "fmi3EnterEventMode");
    FreeInstance3 free_instance = (FreeInstance3)symbol(library, "fmi3FreeInstance");
    DoStep3 do_step = (DoStep3)symbol(library, "fmi3DoStep");
    GetFloat64 get_float64 = (GetFloat64)symbol(library, "fmi3GetFloat64");
    GetString3 get_string = (GetString3)symbol(library, "fmi3GetString");
    StateOp3 get_state = (StateOp3)symbol(library, "fmi3GetFMUState");
    SetState3 set_state = (SetState3)symbol(library, "fmi3SetFMUState");
    StateOp3 free_state = (StateOp3)symbol(library, "fmi3FreeFMUState");
    SizeOp3 serialized_size = (SizeOp3)symbol(library, "fmi3SerializedFMUStateSize");
    Serialize3 serialize = (Serialize3)symbol(library, "fmi3SerializeFMUState");
    Deserialize3 deserialize = (Deserialize3)symbol(library, "fmi3DeserializeFMUState");

    char resources[4096];
    const char *path = strncmp(resource_uri, "file://", 7) == 0 ? resource_uri + 7 : resource_uri;
    snprintf(resources, sizeof resources, "%s/", path);
    fmi3Instance c = instantiate("valgrind3", token, resources, 0, 0, 0, 0, NULL, 0, NULL, quiet_log_message, NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation refused %s\n", token);
        failures++;
        return;
    }
    for (int round = 0; round < 2; round++) {
        expect_ok(enter(c, 0, 0.0, 0.0, 1, 20.0), "fmi3EnterInitializationMode");
        expect_ok(exit_init(c), "fmi3ExitInitializationMode");
        double t = 0.0, last = 0.0;
        fmi3Boolean event, stop, early;
        for (int i = 0; i < 50; i++, t += 0.01) expect_ok(do_step(c, t, 0.01, 1, &event, &stop, &early, &last), "fmi3DoStep");

        /* Every value reference up to 200 as Float64 and as String, known or not: the wrong
         * and unknown ones exercise the error paths (and their messages) as well. */
        for (fmi3ValueReference vr = 0; vr < 200; vr++) {
            double value;
            const char *text;
            (void)get_float64(c, &vr, 1, &value, 1);
            (void)get_string(c, &vr, 1, &text, 1);
        }
        (void)enter_event_mode(c); /* refused: no event mode */

        void *state = NULL, *restored = NULL;
        size_t size = 0;
        expect_ok(get_state(c, &state), "fmi3GetFMUState");
        expect_ok(serialized_size(c, state, &size), "fmi3SerializedFMUStateSize");
        unsigned char *bytes = malloc(size);
        expect_ok(serialize(c, state, bytes, size), "fmi3SerializeFMUState");
        expect_ok(deserialize(c, bytes, size, &restored), "fmi3DeserializeFMUState");
        free(bytes);
        for (int i = 0; i < 10; i++, t += 0.01) expect_ok(do_step(c, t, 0.01, 1, &event, &stop, &early, &last), "fmi3DoStep");
        expect_ok(set_state(c, restored), "fmi3SetFMUState");
        expect_ok(free_state(c, &restored), "fmi3FreeFMUState");
        /* One state is left for fmi3FreeInstance to free. */
        (void)state;
        expect_ok(terminate(c), "fmi3Terminate");
        if (round == 0) expect_ok(reset(c), "fmi3Reset");
    }
    free_instance(c);
}

int main(int argc, char **argv) {
    if (argc < 6 || (argc - 4) % 2 != 0 || (strcmp(argv[1], "same") && strcmp(argv[1], "reload"))) {
        fprintf(stderr, "usage: %s (same|reload) LIBRARY CYCLES GUID RESOURCE_URI [GUID RESOURCE_URI ...]\n", argv[0]);
        return 2;
    }
    int reload = strcmp(argv[1], "reload") == 0;
    int cycles = atoi(argv[3]);
    void *library = NULL;
    for (int cycle = 0; cycle < cycles; cycle++) {
        if (!library) library = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
        if (!library) {
            fprintf(stderr, "dlopen: %s\n", dlerror());
            return 2;
        }
        for (int m = 4; m + 1 < argc; m += 2) {
            life_cycle(library, argv[m], argv[m + 1]);
            life_cycle3(library, argv[m], argv[m + 1]);
        }
        if (reload) {
            dlclose(library);
            library = NULL;
        }
    }
    if (library) dlclose(library);
    printf("%d cycles (%s) of %d models, FMI 2.0 and 3.0: %d failed calls\n", cycles, argv[1], (argc - 4) / 2, failures);
    return failures ? 1 : 0;
}
