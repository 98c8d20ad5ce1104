//! Property tests over random small missions: the branch-and-bound best equals brute
//! force, schedules honour every enables and commitment, missing enablers give 0.

use proptest::prelude::*;
use std::collections::{BTreeMap, HashMap};
use taems::dtc::{all_alternatives, best_alternative, best_alternatives, evaluate_methods, Criteria, Stats};
use taems::format::parse_toml;
use taems::schedule::Plan;
use taems::sim::{coordinate, BusConfig};
use taems::Tree;

const QAFS: [&str; 10] = [
    "q_min", "q_max", "q_sum", "q_sum_all", "q_exactly_one", "q_last", "q_seq_min", "q_seq_max", "q_seq_sum", "q_seq_last",
];

#[derive(Debug, Clone)]
enum Shape {
    Method { agent: u8, q: u8, d: u8, c: u8 },
    Task { qaf: usize, kids: Vec<Shape> },
}

fn shape() -> impl Strategy<Value = Shape> {
    let leaf = (0u8..2, 1u8..6, 0u8..8, 0u8..8).prop_map(|(agent, q, d, c)| Shape::Method { agent, q, d, c });
    leaf.prop_recursive(3, 14, 3, |inner| {
        (0usize..QAFS.len(), prop::collection::vec(inner, 1..4)).prop_map(|(qaf, kids)| Shape::Task { qaf, kids })
    })
}

/// Renders a shape as a native mission file; `enables` pairs index the methods
/// (below 20) or the tasks (20 and up).
fn render(root: &Shape, enables: &[(usize, usize)]) -> String {
    let mut tasks = String::new();
    let mut methods = String::new();
    let mut count = (0usize, 0usize);
    fn walk(s: &Shape, tasks: &mut String, methods: &mut String, count: &mut (usize, usize)) -> String {
        match s {
            Shape::Method { agent, q, d, c } => {
                let label = format!("m{}", count.1);
                count.1 += 1;
                let agent = if *agent == 0 { "a" } else { "b" };
                methods.push_str(&format!(
                    "[[method]]\nlabel = \"{label}\"\nagent = \"{agent}\"\nquality = {q}\nduration_s = {d}\ncost = {c}\n\n"
                ));
                label
            }
            Shape::Task { qaf, kids } => {
                let label = format!("t{}", count.0);
                count.0 += 1;
                let names: Vec<String> = kids.iter().map(|k| walk(k, tasks, methods, count)).collect();
                let list: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
                tasks.push_str(&format!(
                    "[[task]]\nlabel = \"{label}\"\nqaf = \"{}\"\nsubtasks = [{}]\n\n",
                    QAFS[*qaf],
                    list.join(", ")
                ));
                label
            }
        }
    }
    let root = match root {
        Shape::Method { .. } => Shape::Task { qaf: 0, kids: vec![root.clone()] },
        s => s.clone(),
    };
    walk(&root, &mut tasks, &mut methods, &mut count);
    let (n_tasks, n) = count;
    let end = |x: usize| if x >= 20 { format!("t{}", (x - 20) % n_tasks) } else { format!("m{}", x % n) };
    let mut nles = String::new();
    for (k, &(x, y)) in enables.iter().enumerate() {
        let (a, b) = (end(x), end(y));
        if (x >= 20 || y >= 20 || x % n < y % n) && a != b {
            nles.push_str(&format!("[[nle]]\nlabel = \"e{k}\"\nkind = \"enables\"\nfrom = \"{a}\"\nto = \"{b}\"\ndelay_s = 1\n\n"));
        }
    }
    format!("agents = [\"a\", \"b\"]\nroot = \"t0\"\n\n{tasks}{methods}{nles}")
}

fn mission() -> impl Strategy<Value = Tree> {
    (shape(), prop::collection::vec((0usize..20, 0usize..20), 0..4)).prop_map(|(s, e)| {
        let src = render(&s, &e);
        parse_toml("random.toml", &src).unwrap_or_else(|err| panic!("{err}\n{src}"))
    })
}

/// Missions whose enables may also start or end at tasks (those the validation
/// refuses, such as cycles, are left out).
fn mission_with_task_enables() -> impl Strategy<Value = Tree> {
    (shape(), prop::collection::vec((0usize..40, 0usize..40), 1..5))
        .prop_filter_map("invalid mission", |(s, e)| parse_toml("random.toml", &render(&s, &e)).ok())
}

fn criteria() -> impl Strategy<Value = Criteria> {
    (0u8..4, 0u8..4, 0u8..4).prop_map(|(q, c, d)| {
        let mut k = Criteria::default();
        k.goodness.quality = f64::from(q);
        k.goodness.cost = f64::from(c);
        k.goodness.duration = f64::from(d);
        k
    })
}

fn check_precedences(plan: &Plan, start: &HashMap<String, f64>, end: &HashMap<String, f64>, tree: &Tree) -> Result<(), TestCaseError> {
    for p in &plan.precedences {
        let (f, t) = (tree.label(p.from), tree.label(p.to));
        prop_assert!(start[t] + 1e-9 >= end[f] + p.lag_s, "{} starts {} before {} ends {} + {}", t, start[t], f, end[f], p.lag_s);
    }
    Ok(())
}

/// The branch-and-bound best (and best three) have the ratings of brute force's.
fn same_best_as_brute_force(tree: &Tree, crit: &Criteria) -> Result<(), TestCaseError> {
    let stats = Stats::from_tree(tree);
    let brute = all_alternatives(tree, &stats, crit, 100_000);
    let best = best_alternative(tree, &stats, crit);
    match (brute, best) {
        (Ok(all), Ok(b)) => {
            prop_assert!((all[0].rating - b.rating).abs() < 1e-9, "bnb {} brute {}", b.rating, all[0].rating);
            let k = best_alternatives(tree, &stats, crit, 3).unwrap();
            for (x, y) in k.iter().zip(all.iter()) {
                prop_assert!((x.rating - y.rating).abs() < 1e-9);
            }
            for a in &all {
                prop_assert!(a.quality > 0.0);
            }
        }
        (Err(_), Err(_)) => {}
        (a, b) => prop_assert!(false, "brute {:?} vs bnb {:?}", a.map(|v| v.len()), b.map(|x| x.rating)),
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn best_equals_brute_force(tree in mission(), crit in criteria()) {
        same_best_as_brute_force(&tree, &crit)?;
    }

    #[test]
    fn best_equals_brute_force_with_task_enables(tree in mission_with_task_enables(), crit in criteria()) {
        same_best_as_brute_force(&tree, &crit)?;
    }

    #[test]
    fn schedules_respect_enables_and_commitments(tree in mission()) {
        let stats = Stats::from_tree(&tree);
        let Ok(best) = best_alternative(&tree, &stats, &Criteria::default()) else { return Ok(()) };
        let Ok(plan) = Plan::new(&tree, &stats, &best.methods) else { return Ok(()) };
        let times = plan.all_times();
        let start: HashMap<String, f64> = times.iter().map(|t| (tree.label(t.method).to_string(), t.start_s)).collect();
        let end: HashMap<String, f64> = times.iter().map(|t| (tree.label(t.method).to_string(), t.end_s)).collect();
        check_precedences(&plan, &start, &end, &tree)?;
        // The distributed final schedules must honour every precedence too, and equal
        // the centralised layout.
        let report = coordinate(&tree, &Criteria::default(), BTreeMap::new(), BusConfig::default()).unwrap();
        let mut ds = HashMap::new();
        let mut de = HashMap::new();
        for entries in report.final_.values() {
            for e in entries.iter().filter(|e| e.label != "slack") {
                ds.insert(e.label.clone(), e.start_s);
                de.insert(e.label.clone(), e.end_s);
            }
        }
        check_precedences(&plan, &ds, &de, &tree)?;
        for (label, s) in &start {
            prop_assert!((ds[label] - s).abs() < 1e-9, "{} distributed {} central {}", label, ds[label], s);
        }
    }

    #[test]
    fn missing_enabler_gives_zero_quality(tree in mission()) {
        let stats = Stats::from_tree(&tree);
        for e in &tree.nles {
            let (Some(_), Some(to)) = (e.from_node(), e.to_node()) else { continue };
            let q = evaluate_methods(&tree, &stats, &[to]);
            prop_assert_eq!(q.quality, 0.0);
        }
    }
}
