//! Semantics through whole missions, aimed at the pitfalls of earlier implementations.

use taems::dtc::{all_alternatives, best_alternative, evaluate_methods, Criteria, DtcError, Stats};
use taems::format::parse_toml;
use taems::schedule::Plan;
use taems::Tree;

fn tree(src: &str) -> Tree {
    parse_toml("t.toml", src).unwrap_or_else(|e| panic!("{e}"))
}

fn methods(t: &Tree, labels: &[&str]) -> Vec<taems::NodeId> {
    labels.iter().map(|l| t.find(l).unwrap()).collect()
}

const TWO_OR_UNDER_SUM: &str = r#"
root = "r"
[[task]]
label = "r"
qaf = "q_sum"
subtasks = ["x", "y"]
[[task]]
label = "x"
qaf = "q_max"
subtasks = ["x1", "x2"]
[[task]]
label = "y"
qaf = "q_max"
subtasks = ["y1", "y2"]
[[method]]
label = "x1"
agent = "a"
[[method]]
label = "x2"
agent = "a"
quality = 2
[[method]]
label = "y1"
agent = "b"
[[method]]
label = "y2"
agent = "b"
quality = 3
"#;

#[test]
fn q_sum_combines_every_alternative_of_every_child() {
    let t = tree(TWO_OR_UNDER_SUM);
    let all = all_alternatives(&t, &Stats::from_tree(&t), &Criteria::default(), 100).unwrap();
    // (2 + 1) * (2 + 1) - 1 non-empty combinations.
    assert_eq!(all.len(), 8);
    let best = best_alternative(&t, &Stats::from_tree(&t), &Criteria { goodness: taems::dtc::Sliders { quality: 1.0, cost: 0.0, duration: 0.0 }, ..Criteria::default() }).unwrap();
    assert_eq!(best.quality, 5.0);
    assert_eq!(best.methods, methods(&t, &["x2", "y2"]));
}

#[test]
fn and_with_a_zero_quality_child_has_no_alternative() {
    let t = tree("root = \"r\"\n[[task]]\nlabel = \"r\"\nqaf = \"q_sum_all\"\nsubtasks = [\"a\", \"b\"]\n[[method]]\nlabel = \"a\"\nagent = \"x\"\n[[method]]\nlabel = \"b\"\nagent = \"x\"\nquality = 0\n");
    assert_eq!(best_alternative(&t, &Stats::from_tree(&t), &Criteria::default()), Err(DtcError::NoAlternative));
}

#[test]
fn durations_on_different_agents_are_a_max() {
    let t = tree("root = \"r\"\n[[task]]\nlabel = \"r\"\nqaf = \"q_min\"\nsubtasks = [\"a\", \"b\", \"c\"]\n[[method]]\nlabel = \"a\"\nagent = \"x\"\nduration_s = 5\n[[method]]\nlabel = \"b\"\nagent = \"y\"\nduration_s = 7\n[[method]]\nlabel = \"c\"\nagent = \"x\"\nduration_s = 1\n");
    let s = Stats::from_tree(&t);
    let best = best_alternative(&t, &s, &Criteria::default()).unwrap();
    assert_eq!(best.duration_s, 7.0);
    let plan = Plan::new(&t, &s, &best.methods).unwrap();
    assert_eq!(Plan::makespan_s(&plan.all_times()), 7.0);
}

#[test]
fn exactly_one_offers_each_child_alone() {
    let t = tree("root = \"r\"\n[[task]]\nlabel = \"r\"\nqaf = \"q_exactly_one\"\nsubtasks = [\"a\", \"b\"]\n[[method]]\nlabel = \"a\"\nagent = \"x\"\n[[method]]\nlabel = \"b\"\nagent = \"x\"\n");
    let all = all_alternatives(&t, &Stats::from_tree(&t), &Criteria::default(), 10).unwrap();
    assert_eq!(all.len(), 2);
    assert!(all.iter().all(|a| a.methods.len() == 1));
    assert_eq!(evaluate_methods(&t, &Stats::from_tree(&t), &methods(&t, &["a", "b"])).quality, 1.0);
}

#[test]
fn consumption_without_a_model_still_consumes_and_limits_bite() {
    let src = r#"
root = "r"
[[task]]
label = "r"
qaf = "q_sum_all"
subtasks = ["fly", "turn"]
[[method]]
label = "fly"
agent = "uav"
duration_s = 10
[[method]]
label = "turn"
agent = "uav"
quality = 4
[[resource]]
label = "battery"
state = 50
depleted_at = 0
[[nle]]
label = "drain"
kind = "consumes"
from = "fly"
to = "battery"
amount = 6
[[nle]]
label = "weak"
kind = "limits"
from = "battery"
to = "turn"
quality_power = 0.5
"#;
    let t = tree(src);
    let s = Stats::from_tree(&t);
    // 6 per second for 10 s empties the battery: turning loses half its quality.
    let q = evaluate_methods(&t, &s, &methods(&t, &["fly", "turn"]));
    assert_eq!(q.quality, 3.0);
    let t2 = tree(&src.replace("amount = 6", "amount = 1"));
    let q2 = evaluate_methods(&t2, &Stats::from_tree(&t2), &methods(&t2, &["fly", "turn"]));
    assert_eq!(q2.quality, 5.0);
    let t3 = tree(&src.replace("amount = 6", "amount = 6\nmodel = \"duration_independent\""));
    let q3 = evaluate_methods(&t3, &Stats::from_tree(&t3), &methods(&t3, &["fly", "turn"]));
    assert_eq!(q3.quality, 5.0);
}

#[test]
fn outcome_conditioned_and_soft_relationships() {
    let src = r#"
root = "r"
[[task]]
label = "r"
qaf = "q_sum_all"
subtasks = ["a", "b"]
[[method]]
label = "a"
agent = "x"
[[method.outcome]]
name = "ok"
density = 0.8
quality = 1
duration_s = 2
[[method.outcome]]
name = "poor"
density = 0.2
quality = 1
duration_s = 4
[[method]]
label = "b"
agent = "y"
quality = 10
duration_s = 10
cost = 10
[[nle]]
label = "f"
kind = "facilitates"
from = "a"
to = "b"
from_outcome = "ok"
quality_power = 0.5
duration_power = 0.5
cost_power = 0.5
"#;
    let t = tree(src);
    let s = Stats::from_tree(&t);
    let q = evaluate_methods(&t, &s, &methods(&t, &["a", "b"]));
    // b: 0.8 · 15 + 0.2 · 10 = 14, plus a's 1.
    assert!((q.quality - 15.0).abs() < 1e-9, "{q:?}");
    assert!((q.cost - (0.8 * 5.0 + 0.2 * 10.0)).abs() < 1e-9);
    let plan = Plan::new(&t, &s, &methods(&t, &["a", "b"])).unwrap();
    assert!((plan.duration_s[&t.find("b").unwrap()] - 6.0).abs() < 1e-9);
    // Hindering is the mirror image.
    let h = tree(&src.replace("facilitates", "hinders"));
    let qh = evaluate_methods(&h, &Stats::from_tree(&h), &methods(&h, &["a", "b"]));
    assert!((qh.quality - (1.0 + 0.8 * 5.0 + 0.2 * 10.0)).abs() < 1e-9);
}

#[test]
fn enables_and_disables_order_the_schedule() {
    let src = r#"
root = "r"
[[task]]
label = "r"
qaf = "q_min"
subtasks = ["a", "b", "c"]
[[method]]
label = "a"
agent = "x"
duration_s = 3
[[method]]
label = "b"
agent = "y"
duration_s = 2
[[method]]
label = "c"
agent = "y"
duration_s = 1
[[nle]]
label = "e"
kind = "enables"
from = "a"
to = "b"
delay_s = 2
[[nle]]
label = "d"
kind = "disables"
from = "b"
to = "c"
"#;
    let t = tree(src);
    let s = Stats::from_tree(&t);
    let plan = Plan::new(&t, &s, &t.methods_in_order()).unwrap();
    let times = plan.all_times();
    let at = |l: &str| *times.iter().find(|x| x.method == t.find(l).unwrap()).unwrap();
    assert_eq!(at("b").start_s, 5.0);
    // c must run before its disabler b.
    assert!(at("c").end_s <= at("b").start_s);
    let e = plan.entries("y", &times);
    assert_eq!(e[0].label, "c");
    assert_eq!(e[1].label, "slack");
}

#[test]
fn composed_deadlines_and_earliest_starts() {
    let src = "root = \"r\"\n[[task]]\nlabel = \"r\"\nqaf = \"q_min\"\nsubtasks = [\"t\"]\nearliest_start_s = 4\ndeadline_s = 9\n[[task]]\nlabel = \"t\"\nqaf = \"q_min\"\nsubtasks = [\"m\"]\nearliest_start_s = 2\ndeadline_s = 20\n[[method]]\nlabel = \"m\"\nagent = \"x\"\nduration_s = 6\n";
    let t = tree(src);
    let m = t.find("m").unwrap();
    assert_eq!(t.composed_earliest_start_s(m), 4.0);
    assert_eq!(t.composed_deadline_s(m), Some(9.0));
    let s = Stats::from_tree(&t);
    let plan = Plan::new(&t, &s, &[m]).unwrap();
    let times = plan.all_times();
    assert_eq!(times[0].start_s, 4.0);
    assert_eq!(plan.late(&times), vec![m]);
}

#[test]
fn facilitators_run_first_when_the_hard_order_allows() {
    let src = "root = \"r\"\n[[task]]\nlabel = \"r\"\nqaf = \"q_sum_all\"\nsubtasks = [\"a\", \"b\"]\n[[method]]\nlabel = \"a\"\nagent = \"x\"\nduration_s = 4\n[[method]]\nlabel = \"b\"\nagent = \"x\"\nduration_s = 1\n[[nle]]\nlabel = \"f\"\nkind = \"facilitates\"\nfrom = \"b\"\nto = \"a\"\nduration_power = 0.5\n";
    let t = tree(src);
    let s = Stats::from_tree(&t);
    let plan = Plan::new(&t, &s, &t.methods_in_order()).unwrap();
    let e = plan.entries("x", &plan.all_times());
    let order: Vec<&str> = e.iter().map(|x| x.label.as_str()).collect();
    assert_eq!(order, ["b", "a"]);
    assert_eq!(e[1].end_s, 3.0);
    // Under a q_seq task the listed order is hard and wins.
    let seq = tree(&src.replace("q_sum_all", "q_seq_sum"));
    let plan = Plan::new(&seq, &Stats::from_tree(&seq), &seq.methods_in_order()).unwrap();
    let order: Vec<String> = plan.entries("x", &plan.all_times()).into_iter().map(|x| x.label).collect();
    assert_eq!(order, ["a", "b"]);
}
