//! `cargo bench -p taems`: the paper tree, random trees, coordination of many agents.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::hint::black_box;
use taems::dtc::{best_alternative, Criteria, Stats};
use taems::format::parse_toml;
use taems::sim::{coordinate, BusConfig};
use taems::Tree;

/// A random mission: `or_nodes` q_max tasks of two q_seq_sum children each under a
/// q_sum_all root, `methods` methods spread over them, `agents` agents, and a forward
/// enables between consecutive groups every few groups.
fn random_tree(methods: usize, or_nodes: usize, agents: usize, seed: u64) -> Tree {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let per_child = (methods / (2 * or_nodes)).max(1);
    let mut src = String::from("root = \"root\"\nagents = [");
    src += &(0..agents).map(|a| format!("\"a{a}\"")).collect::<Vec<_>>().join(", ");
    src += "]\n\n";
    let ors: Vec<String> = (0..or_nodes).map(|i| format!("\"or{i}\"")).collect();
    src += &format!("[[task]]\nlabel = \"root\"\nqaf = \"q_sum_all\"\nsubtasks = [{}]\n\n", ors.join(", "));
    let mut m = 0;
    let mut first_of_group = Vec::new();
    for i in 0..or_nodes {
        src += &format!("[[task]]\nlabel = \"or{i}\"\nqaf = \"q_max\"\nsubtasks = [\"or{i}_a\", \"or{i}_b\"]\n\n");
        for side in ["a", "b"] {
            let labels: Vec<String> = (m..m + per_child).map(|k| format!("\"m{k}\"")).collect();
            src += &format!("[[task]]\nlabel = \"or{i}_{side}\"\nqaf = \"q_seq_sum\"\nsubtasks = [{}]\n\n", labels.join(", "));
            if side == "a" {
                first_of_group.push(m);
            }
            for k in m..m + per_child {
                let agent = rng.random_range(0..agents);
                let q = rng.random_range(1..10);
                let d = rng.random_range(1..20);
                let c = rng.random_range(1..20);
                src += &format!("[[method]]\nlabel = \"m{k}\"\nagent = \"a{agent}\"\nquality = {q}\nduration_s = {d}\ncost = {c}\n\n");
            }
            m += per_child;
        }
    }
    for (g, pair) in first_of_group.windows(2).enumerate().filter(|(g, _)| g % 3 == 0) {
        src += &format!("[[nle]]\nlabel = \"e{g}\"\nkind = \"enables\"\nfrom = \"m{}\"\nto = \"m{}\"\n\n", pair[0], pair[1]);
    }
    parse_toml("random.toml", &src).expect("generated mission parses")
}

fn benches(c: &mut Criterion) {
    let paper = parse_toml("paper.toml", include_str!("../examples/paper_section4.toml")).unwrap();
    let criteria = Criteria::default();
    c.bench_function("paper/coordinate", |b| {
        b.iter(|| coordinate(black_box(&paper), &criteria, BTreeMap::new(), BusConfig::default()).unwrap())
    });
    let mut g = c.benchmark_group("best_alternative");
    for (methods, ors) in [(50, 10), (200, 40), (1000, 100)] {
        let tree = random_tree(methods, ors, 2, 7);
        let stats = Stats::from_tree(&tree);
        g.bench_with_input(BenchmarkId::new("methods", format!("{methods}/{ors}")), &tree, |b, t| {
            b.iter(|| best_alternative(black_box(t), &stats, &criteria).unwrap())
        });
    }
    g.finish();
    let mut g = c.benchmark_group("coordinate_agents");
    for agents in [2, 4, 8, 16] {
        let tree = random_tree(8 * agents, agents, agents, 11);
        g.bench_with_input(BenchmarkId::from_parameter(agents), &tree, |b, t| {
            b.iter(|| coordinate(black_box(t), &criteria, BTreeMap::new(), BusConfig::default()).unwrap())
        });
    }
    g.finish();
}

criterion_group! {
    name = taems_benches;
    config = Criterion::default().sample_size(10).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = benches
}
criterion_main!(taems_benches);
