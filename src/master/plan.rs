//! The propagation plan of a communication point: which outputs are read, in which calls,
//! and when each connection's value is passed on, derived from the declared direct
//! feedthrough. Knows nodes and connections only, not the FMUs.

/// The plan: its moves in order, the latest value of every node (at the node's position in
/// the plan) and each node's slot.
#[derive(Default)]
pub(super) struct Plan {
    pub(super) actions: Vec<Action>,
    pub(super) slots: Vec<f64>,
    pub(super) position: Vec<usize>,
}

/// How the master reads an output: connected outputs are Real; watched ones may be any
/// numeric type (held as f64 in their slot).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum ReadType {
    Real,
    Integer,
    Boolean,
}

/// One move of the propagation plan: read outputs of one component straight into a run of
/// slots, or gather slots into the inputs of one component. The nodes of one Get own
/// consecutive slots, so a Real read needs no copy; the buffers keep calls allocation-free.
pub(super) enum Action {
    Get { component: usize, read: ReadType, vrs: Vec<u32>, nodes: Vec<usize>, slots: std::ops::Range<usize>, ints: Vec<i32> },
    Set { component: usize, write: ReadType, vrs: Vec<u32>, nodes: Vec<usize>, sources: Vec<usize>, scratch: Vec<f64>, ints: Vec<i32> },
}

/// An output the master reads each communication point: connected, watched, or both.
pub(super) struct Node {
    pub(super) component: usize,
    pub(super) name: String,
    pub(super) vr: u32,
    pub(super) read: ReadType,
    /// Connections that must be passed on before this read: those into the inputs it has
    /// direct feedthrough from (their sources are read before it).
    pub(super) waits_for: Vec<usize>,
    pub(super) connected: bool,
}

pub(super) struct Connection {
    pub(super) from: usize,
    pub(super) to_component: usize,
    pub(super) to_vr: u32,
    /// The type of both ends (value references are unique per type only).
    pub(super) kind: ReadType,
}

impl Plan {
    /// The plan, level by level. A node's level is one more than the highest of
    /// the nodes it waits on, so the nodes of one level never wait on each other. Each level
    /// reads its nodes with one call per component and type, then passes the values just read
    /// on with one call per receiving component. (Passing each connection as late as allowed
    /// saves a call or two per point and nothing measurable: BENCHMARKS.md.)
    pub(super) fn build(nodes: &[Node], connections: &[Connection]) -> std::result::Result<Plan, Vec<usize>> {
        let depends: Vec<Vec<usize>> = nodes.iter().map(|n| n.waits_for.iter().map(|&k| connections[k].from).collect()).collect();
        let order = topological_order(&depends)?;
        let mut level = vec![0usize; nodes.len()];
        // (Under Jacobi connected outputs wait for nothing, so they are all on level 0 and a
        // watched output that waits for a connection is read on level 1, after the inputs are set.)
        for &i in &order {
            level[i] = depends[i].iter().map(|&d| level[d] + 1).max().unwrap_or(0);
        }
        let levels = level.iter().copied().max().map_or(0, |m| m + 1);
        let mut plan = Vec::new();
        let mut position = vec![0; nodes.len()];
        let mut next_slot = 0;
        for l in 0..levels {
            let at_level: Vec<usize> = order.iter().copied().filter(|&i| level[i] == l).collect();
            let reads = grouped(at_level.iter().map(|&i| ((nodes[i].component, nodes[i].read), nodes[i].vr, i)));
            for ((component, read), vrs, nodes) in reads {
                for (k, &node) in nodes.iter().enumerate() {
                    position[node] = next_slot + k;
                }
                let slots = next_slot..next_slot + nodes.len();
                next_slot = slots.end;
                plan.push(Action::Get { component, read, ints: vec![0; vrs.len()], vrs, nodes, slots });
            }
            let sinks = connections.iter().filter(|k| level[k.from] == l).map(|k| ((k.to_component, k.kind), k.to_vr, k.from));
            for ((component, write), vrs, from) in grouped(sinks) {
                let sources = from.iter().map(|&n| position[n]).collect();
                plan.push(Action::Set {
                    component,
                    write,
                    scratch: vec![0.0; vrs.len()],
                    ints: vec![0; vrs.len()],
                    vrs,
                    nodes: from,
                    sources,
                });
            }
        }
        Ok(Plan { actions: plan, slots: vec![0.0; nodes.len()], position })
    }
}

/// (key, value references, nodes) per key, in order of first appearance.
fn grouped<K: PartialEq>(items: impl Iterator<Item = (K, u32, usize)>) -> Vec<(K, Vec<u32>, Vec<usize>)> {
    let mut groups: Vec<(K, Vec<u32>, Vec<usize>)> = Vec::new();
    for (key, vr, slot) in items {
        match groups.iter_mut().find(|(k, _, _)| *k == key) {
            Some((_, vrs, slots)) => {
                vrs.push(vr);
                slots.push(slot);
            }
            None => groups.push((key, vec![vr], vec![slot])),
        }
    }
    groups
}

/// Sets the start value of variable `name` from a TOML value of its type (an enumeration
/// also by its item's name).
/// Kahn's algorithm, ties broken by index so the order is deterministic; on a cycle, the
/// nodes of one cycle.
fn topological_order(depends: &[Vec<usize>]) -> std::result::Result<Vec<usize>, Vec<usize>> {
    let n = depends.len();
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let next = (0..n).find(|&i| !done[i] && depends[i].iter().all(|&d| done[d]));
        match next {
            Some(i) => {
                done[i] = true;
                order.push(i);
            }
            None => {
                // Walk dependencies among the remaining nodes until one repeats.
                let mut path = vec![(0..n).find(|&i| !done[i]).expect("some node remains")];
                loop {
                    let last = *path.last().unwrap();
                    let dep = *depends[last].iter().find(|&&d| !done[d]).expect("a remaining node waits on a remaining node");
                    if let Some(at) = path.iter().position(|&p| p == dep) {
                        let mut cycle: Vec<usize> = path[at..].to_vec();
                        cycle.reverse();
                        cycle.push(cycle[0]);
                        return Err(cycle);
                    }
                    path.push(dep);
                }
            }
        }
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topological_order_and_cycles() {
        assert_eq!(topological_order(&[vec![1], vec![], vec![0, 1]]), Ok(vec![1, 0, 2]));
        let cycle = topological_order(&[vec![2], vec![0], vec![1], vec![]]).unwrap_err();
        assert_eq!(cycle.first(), cycle.last());
        assert_eq!(cycle.len(), 4);
    }
}
