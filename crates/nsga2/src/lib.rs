//! NSGA-II after Deb, Pratap, Agarwal and Meyarivan (2002): fast non-dominated sorting,
//! crowding distance, binary tournaments on (rank, crowding), simulated binary crossover,
//! polynomial mutation and constraint domination.
//!
//! Deterministic for a given seed: random numbers are drawn on one thread only, while the
//! objectives of a generation are evaluated in parallel (rayon) and collected in order, so the
//! thread count does not change the result either.

use std::ops::ControlFlow;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// What one evaluation returns: objectives to minimise and the total constraint violation
/// (0 when feasible, positive otherwise).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub objectives: Vec<f64>,
    pub violation: f64,
    /// Further figures of the evaluation the caller wants back (not optimised).
    pub data: Vec<f64>,
}

impl Evaluation {
    pub fn feasible(objectives: Vec<f64>) -> Self {
        Self { objectives, violation: 0.0, data: Vec::new() }
    }
}

pub trait Problem: Sync {
    /// Lower and upper bound of every decision variable.
    fn bounds(&self) -> Vec<(f64, f64)>;
    fn evaluate(&self, x: &[f64]) -> Evaluation;
}

#[derive(Debug, Clone)]
pub struct Settings {
    pub population: usize,
    pub generations: usize,
    pub seed: u64,
    /// Crossover probability per pair and SBX distribution index.
    pub crossover_probability: f64,
    pub crossover_eta: f64,
    /// Mutation probability per variable (None: 1 / number of variables) and distribution index.
    pub mutation_probability: Option<f64>,
    pub mutation_eta: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            population: 100,
            generations: 250,
            seed: 1,
            crossover_probability: 0.9,
            crossover_eta: 15.0,
            mutation_probability: None,
            mutation_eta: 20.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Individual {
    pub x: Vec<f64>,
    pub evaluation: Evaluation,
    pub rank: usize,
    pub crowding: f64,
}

/// Constraint domination: a feasible solution beats an infeasible one, the smaller violation
/// wins between infeasible ones, and Pareto domination decides between feasible ones.
pub fn constrained_dominates(a: &Evaluation, b: &Evaluation) -> bool {
    match (a.violation > 0.0, b.violation > 0.0) {
        (false, true) => true,
        (true, false) => false,
        (true, true) => a.violation < b.violation,
        (false, false) => dominates(&a.objectives, &b.objectives),
    }
}

/// Pareto domination for minimisation.
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| x <= y) && a.iter().zip(b).any(|(x, y)| x < y)
}

/// Fast non-dominated sorting: the fronts as index lists, best first.
pub fn non_dominated_fronts(evaluations: &[&Evaluation]) -> Vec<Vec<usize>> {
    let n = evaluations.len();
    let mut dominated_by_me: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut domination_count = vec![0usize; n];
    for p in 0..n {
        for q in (p + 1)..n {
            if constrained_dominates(evaluations[p], evaluations[q]) {
                dominated_by_me[p].push(q);
                domination_count[q] += 1;
            } else if constrained_dominates(evaluations[q], evaluations[p]) {
                dominated_by_me[q].push(p);
                domination_count[p] += 1;
            }
        }
    }
    let mut fronts = Vec::new();
    let mut current: Vec<usize> = (0..n).filter(|&i| domination_count[i] == 0).collect();
    while !current.is_empty() {
        let mut next = Vec::new();
        for &p in &current {
            for &q in &dominated_by_me[p] {
                domination_count[q] -= 1;
                if domination_count[q] == 0 {
                    next.push(q);
                }
            }
        }
        next.sort_unstable();
        fronts.push(std::mem::replace(&mut current, next));
    }
    fronts
}

/// Crowding distance of each member of one front (boundary points: infinity).
pub fn crowding_distances(front: &[&Evaluation]) -> Vec<f64> {
    let n = front.len();
    let mut distance = vec![0.0; n];
    if n == 0 {
        return distance;
    }
    let m = front[0].objectives.len();
    for k in 0..m {
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| front[a].objectives[k].total_cmp(&front[b].objectives[k]));
        let (lo, hi) = (front[order[0]].objectives[k], front[order[n - 1]].objectives[k]);
        distance[order[0]] = f64::INFINITY;
        distance[order[n - 1]] = f64::INFINITY;
        if hi > lo {
            for w in 1..n.saturating_sub(1) {
                distance[order[w]] += (front[order[w + 1]].objectives[k] - front[order[w - 1]].objectives[k]) / (hi - lo);
            }
        }
    }
    distance
}

/// Sorts a population into ranks and crowding distances (in place).
fn assign_rank_and_crowding(population: &mut [Individual]) {
    let evaluations: Vec<&Evaluation> = population.iter().map(|i| &i.evaluation).collect();
    let fronts = non_dominated_fronts(&evaluations);
    let mut ranks = vec![0; population.len()];
    let mut crowding = vec![0.0; population.len()];
    for (rank, front) in fronts.iter().enumerate() {
        let members: Vec<&Evaluation> = front.iter().map(|&i| evaluations[i]).collect();
        for (&i, d) in front.iter().zip(crowding_distances(&members)) {
            ranks[i] = rank;
            crowding[i] = d;
        }
    }
    for (i, individual) in population.iter_mut().enumerate() {
        individual.rank = ranks[i];
        individual.crowding = crowding[i];
    }
}

fn better(a: &Individual, b: &Individual) -> bool {
    a.rank < b.rank || (a.rank == b.rank && a.crowding > b.crowding)
}

fn tournament<'a>(population: &'a [Individual], rng: &mut ChaCha8Rng) -> &'a Individual {
    let a = &population[rng.random_range(0..population.len())];
    let b = &population[rng.random_range(0..population.len())];
    if better(a, b) {
        a
    } else if better(b, a) {
        b
    } else if rng.random_bool(0.5) {
        a
    } else {
        b
    }
}

/// Simulated binary crossover (Deb and Agrawal 1995), bounded form.
fn sbx(p1: &[f64], p2: &[f64], bounds: &[(f64, f64)], s: &Settings, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>) {
    let (mut c1, mut c2) = (p1.to_vec(), p2.to_vec());
    if !rng.random_bool(s.crossover_probability) {
        return (c1, c2);
    }
    let eta = s.crossover_eta;
    for i in 0..p1.len() {
        if !rng.random_bool(0.5) || (p1[i] - p2[i]).abs() < 1e-14 {
            continue;
        }
        let (lo, hi) = bounds[i];
        let (y1, y2) = if p1[i] < p2[i] { (p1[i], p2[i]) } else { (p2[i], p1[i]) };
        let u: f64 = rng.random();
        let child = |beta: f64, sign: f64| {
            let alpha = 2.0 - beta.powf(-(eta + 1.0));
            let betaq =
                if u <= 1.0 / alpha { (u * alpha).powf(1.0 / (eta + 1.0)) } else { (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0)) };
            0.5 * ((y1 + y2) - sign * betaq * (y2 - y1))
        };
        let a = child(1.0 + 2.0 * (y1 - lo) / (y2 - y1), 1.0).clamp(lo, hi);
        let b = child(1.0 + 2.0 * (hi - y2) / (y2 - y1), -1.0).clamp(lo, hi);
        if rng.random_bool(0.5) {
            c1[i] = b;
            c2[i] = a;
        } else {
            c1[i] = a;
            c2[i] = b;
        }
    }
    (c1, c2)
}

/// Polynomial mutation (Deb and Goyal 1996), bounded form.
fn mutate(x: &mut [f64], bounds: &[(f64, f64)], s: &Settings, rng: &mut ChaCha8Rng) {
    let probability = s.mutation_probability.unwrap_or(1.0 / x.len() as f64);
    let eta = s.mutation_eta;
    for (xi, &(lo, hi)) in x.iter_mut().zip(bounds) {
        if hi <= lo || !rng.random_bool(probability.clamp(0.0, 1.0)) {
            continue;
        }
        let (d1, d2) = ((*xi - lo) / (hi - lo), (hi - *xi) / (hi - lo));
        let u: f64 = rng.random();
        let power = 1.0 / (eta + 1.0);
        let dq = if u < 0.5 {
            (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0)).powf(power) - 1.0
        } else {
            1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0)).powf(power)
        };
        *xi = (*xi + dq * (hi - lo)).clamp(lo, hi);
    }
}

fn evaluate_all<P: Problem>(problem: &P, xs: Vec<Vec<f64>>) -> Vec<Individual> {
    let evaluations: Vec<Evaluation> = xs.par_iter().map(|x| problem.evaluate(x)).collect();
    xs.into_iter().zip(evaluations).map(|(x, evaluation)| Individual { x, evaluation, rank: 0, crowding: 0.0 }).collect()
}

/// What a run leaves: the final population, ranked (rank 0 is its non-dominated front), and
/// the archive of every feasible solution evaluated that nothing evaluated dominates.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub population: Vec<Individual>,
    pub archive: Vec<Individual>,
    /// The progress callback stopped the run before its last generation.
    pub cancelled: bool,
}

/// Adds feasible newcomers to a non-dominated archive, dropping what they dominate.
fn update_archive(archive: &mut Vec<Individual>, newcomers: &[Individual]) {
    for candidate in newcomers.iter().filter(|c| c.evaluation.violation <= 0.0) {
        let objectives = &candidate.evaluation.objectives;
        if archive.iter().any(|a| dominates(&a.evaluation.objectives, objectives) || a.evaluation.objectives == *objectives) {
            continue;
        }
        archive.retain(|a| !dominates(objectives, &a.evaluation.objectives));
        archive.push(Individual { rank: 0, crowding: 0.0, ..candidate.clone() });
    }
}

/// Runs NSGA-II; `progress` hears the generation number after each generation and stops the
/// run after it by returning `ControlFlow::Break` (the outcome then says `cancelled`).
pub fn optimize<P: Problem>(problem: &P, settings: &Settings, progress: &mut dyn FnMut(usize) -> ControlFlow<()>) -> Outcome {
    let mut cancelled = false;
    let bounds = problem.bounds();
    let n = settings.population.max(4) & !1;
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let initial: Vec<Vec<f64>> =
        (0..n).map(|_| bounds.iter().map(|&(lo, hi)| if hi > lo { rng.random_range(lo..=hi) } else { lo }).collect()).collect();
    let mut population = evaluate_all(problem, initial);
    let mut archive = Vec::new();
    update_archive(&mut archive, &population);
    assign_rank_and_crowding(&mut population);
    for generation in 0..settings.generations {
        let mut children = Vec::with_capacity(n);
        while children.len() < n {
            let (p1, p2) = (tournament(&population, &mut rng), tournament(&population, &mut rng));
            let (mut c1, mut c2) = sbx(&p1.x, &p2.x, &bounds, settings, &mut rng);
            mutate(&mut c1, &bounds, settings, &mut rng);
            mutate(&mut c2, &bounds, settings, &mut rng);
            children.push(c1);
            children.push(c2);
        }
        let children = evaluate_all(problem, children);
        update_archive(&mut archive, &children);
        let mut combined = population;
        combined.extend(children);
        population = select(combined, n);
        if progress(generation + 1).is_break() {
            cancelled = true;
            break;
        }
    }
    archive.sort_by(|a, b| {
        a.evaluation
            .objectives
            .iter()
            .zip(&b.evaluation.objectives)
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    Outcome { population, archive, cancelled }
}

/// Elitist survivor selection: whole fronts while they fit, then the most crowded-apart.
fn select(mut combined: Vec<Individual>, n: usize) -> Vec<Individual> {
    assign_rank_and_crowding(&mut combined);
    let mut order: Vec<usize> = (0..combined.len()).collect();
    order.sort_by(|&a, &b| {
        combined[a].rank.cmp(&combined[b].rank).then(combined[b].crowding.total_cmp(&combined[a].crowding)).then(a.cmp(&b))
    });
    let keep: std::collections::HashSet<usize> = order.into_iter().take(n).collect();
    let mut survivors: Vec<Individual> = combined.into_iter().enumerate().filter(|(i, _)| keep.contains(i)).map(|(_, ind)| ind).collect();
    assign_rank_and_crowding(&mut survivors);
    survivors
}

/// The non-dominated, feasible members, sorted by the first objective.
pub fn pareto_front(population: &[Individual]) -> Vec<&Individual> {
    let mut front: Vec<&Individual> = population.iter().filter(|i| i.rank == 0 && i.evaluation.violation <= 0.0).collect();
    front.sort_by(|a, b| a.evaluation.objectives[0].total_cmp(&b.evaluation.objectives[0]));
    front
}

/// Hypervolume of a two-objective point set against a reference point (minimisation).
pub fn hypervolume_2d(points: &[[f64; 2]], reference: [f64; 2]) -> f64 {
    let mut inside: Vec<[f64; 2]> = points.iter().copied().filter(|p| p[0] < reference[0] && p[1] < reference[1]).collect();
    inside.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    // Sweep in f1: keep the points that improve f2; each owns the slab up to the next one.
    let mut front: Vec<[f64; 2]> = Vec::new();
    for p in inside {
        if front.last().is_none_or(|last| p[1] < last[1]) {
            front.push(p);
        }
    }
    front.iter().enumerate().map(|(i, p)| (front.get(i + 1).map_or(reference[0], |q| q[0]) - p[0]) * (reference[1] - p[1])).sum()
}

/// Inverted generational distance: mean distance from each reference-front point to the
/// nearest point found.
pub fn igd(found: &[[f64; 2]], reference_front: &[[f64; 2]]) -> f64 {
    reference_front.iter().map(|r| found.iter().map(|p| (p[0] - r[0]).hypot(p[1] - r[1])).fold(f64::INFINITY, f64::min)).sum::<f64>()
        / reference_front.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domination_and_constraints() {
        assert!(dominates(&[1.0, 2.0], &[1.0, 3.0]));
        assert!(!dominates(&[1.0, 2.0], &[1.0, 2.0]));
        assert!(!dominates(&[0.0, 3.0], &[1.0, 2.0]));
        let feasible = Evaluation::feasible(vec![9.0, 9.0]);
        let infeasible = Evaluation { objectives: vec![0.0, 0.0], violation: 1.0, data: vec![] };
        let less = Evaluation { objectives: vec![5.0, 5.0], violation: 0.5, data: vec![] };
        assert!(constrained_dominates(&feasible, &infeasible));
        assert!(constrained_dominates(&less, &infeasible));
    }

    #[test]
    fn fronts_and_crowding_on_a_hand_made_set() {
        let e = |a: f64, b: f64| Evaluation::feasible(vec![a, b]);
        let set = [e(1.0, 4.0), e(2.0, 2.0), e(4.0, 1.0), e(3.0, 3.0), e(5.0, 5.0)];
        let refs: Vec<&Evaluation> = set.iter().collect();
        assert_eq!(non_dominated_fronts(&refs), vec![vec![0, 1, 2], vec![3], vec![4]]);
        let front: Vec<&Evaluation> = [0, 1, 2].iter().map(|&i| &set[i]).collect();
        let d = crowding_distances(&front);
        assert!(d[0].is_infinite() && d[2].is_infinite());
        assert!((d[1] - (3.0 / 3.0 + 3.0 / 3.0)).abs() < 1e-12);
    }

    #[test]
    fn hypervolume_of_known_sets() {
        assert!((hypervolume_2d(&[[0.0, 0.0]], [1.0, 1.0]) - 1.0).abs() < 1e-12);
        assert!((hypervolume_2d(&[[0.0, 0.5], [0.5, 0.0], [0.6, 0.6]], [1.0, 1.0]) - 0.75).abs() < 1e-12);
        assert_eq!(hypervolume_2d(&[[2.0, 0.0]], [1.0, 1.0]), 0.0);
    }
}
