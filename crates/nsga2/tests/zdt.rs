//! NSGA-II on ZDT1, ZDT2 and ZDT3 (30 variables) against their exact Pareto fronts: after
//! 25 000 evaluations the hypervolume with reference (1.1, 1.1) is at least 99 % of the
//! exact front's. `cargo test -p nsga2 --release -- --nocapture` prints the figures.

use nsga2::{hypervolume_2d, igd, optimize, pareto_front, Evaluation, Problem, Settings};

#[derive(Clone, Copy)]
enum Zdt {
    One,
    Two,
    Three,
}

impl Zdt {
    fn front_f2(self, f1: f64) -> f64 {
        match self {
            Zdt::One => 1.0 - f1.sqrt(),
            Zdt::Two => 1.0 - f1 * f1,
            Zdt::Three => 1.0 - f1.sqrt() - f1 * (10.0 * std::f64::consts::PI * f1).sin(),
        }
    }

    /// The exact front, densely sampled (for ZDT3 only its non-dominated pieces).
    fn exact_front(self) -> Vec<[f64; 2]> {
        let samples: Vec<[f64; 2]> = (0..=20_000).map(|i| i as f64 / 20_000.0).map(|f1| [f1, self.front_f2(f1)]).collect();
        let mut front = Vec::new();
        let mut best = f64::INFINITY;
        for p in samples.iter() {
            // sorted by f1: a point is non-dominated iff its f2 beats every earlier f2
            if p[1] < best {
                best = p[1];
                front.push(*p);
            }
        }
        front
    }
}

impl Problem for Zdt {
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(0.0, 1.0); 30]
    }

    fn evaluate(&self, x: &[f64]) -> Evaluation {
        let f1 = x[0];
        let g = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / (x.len() - 1) as f64;
        let h = match self {
            Zdt::One => 1.0 - (f1 / g).sqrt(),
            Zdt::Two => 1.0 - (f1 / g).powi(2),
            Zdt::Three => 1.0 - (f1 / g).sqrt() - f1 / g * (10.0 * std::f64::consts::PI * f1).sin(),
        };
        Evaluation::feasible(vec![f1, g * h])
    }
}

fn check(problem: Zdt, name: &str) {
    // 100 + 249 x 100 = 25 000 evaluations
    let settings = Settings { population: 100, generations: 249, seed: 7, ..Settings::default() };
    let outcome = optimize(&problem, &settings, &mut |_| std::ops::ControlFlow::Continue(()));
    let points = |set: &[&nsga2::Individual]| -> Vec<[f64; 2]> {
        set.iter().map(|i| [i.evaluation.objectives[0], i.evaluation.objectives[1]]).collect()
    };
    let population = points(&pareto_front(&outcome.population));
    let archive = points(&outcome.archive.iter().collect::<Vec<_>>());
    let exact = problem.exact_front();
    let reference = [1.1, 1.1];
    let exact_volume = hypervolume_2d(&exact, reference);
    let ratio = hypervolume_2d(&archive, reference) / exact_volume;
    let population_ratio = hypervolume_2d(&population, reference) / exact_volume;
    println!(
        "{name}: hypervolume ratio {ratio:.4} (archive, {} points; final population's front alone {population_ratio:.4}, {} points), IGD {:.5} (archive) {:.5} (population)",
        archive.len(),
        population.len(),
        igd(&archive, &exact),
        igd(&population, &exact)
    );
    assert!(ratio >= 0.99, "{name}: hypervolume ratio {ratio}");
    assert!(population_ratio >= 0.98, "{name}: the population's own front {population_ratio}");
}

#[test]
fn zdt1() {
    check(Zdt::One, "ZDT1");
}

#[test]
fn zdt2() {
    check(Zdt::Two, "ZDT2");
}

#[test]
fn zdt3() {
    check(Zdt::Three, "ZDT3");
}

#[test]
fn same_seed_same_result_whatever_the_thread_count() {
    let settings = Settings { population: 40, generations: 20, seed: 3, ..Settings::default() };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| optimize(&Zdt::One, &settings, &mut |_| std::ops::ControlFlow::Continue(())))
    };
    assert_eq!(run(1), run(2));
    let other = optimize(&Zdt::One, &Settings { seed: 4, ..settings.clone() }, &mut |_| std::ops::ControlFlow::Continue(()));
    assert_ne!(run(1), other);
}
