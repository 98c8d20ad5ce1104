//! The fleet's mission as a TÆMS tree in the native format, generated from the
//! scenario and the fleet plan, for a user to read and change and for every
//! vehicle's agent to coordinate on.
//!
//! The root needs every valve (q_sum_all). Each valve is a q_max over every way
//! to reach it that can be done: any UAV alone, any UAV riding any UGV, any UAV
//! lifting any UGV; each way needs all its methods (q_min: every way that turns
//! the valve has quality 1, whatever its number of steps), which carry the
//! energy and duration the planner gave them, with the enables between the
//! vehicles' methods of the paper's mission. Labels are `VALVE/WAY/STEP`, WAY
//! one of `alone-UAV`, `ride-UAV-UGV`, `lift-UAV-UGV`, and STEP the paper's
//! method label, which names the behaviour.
//!
//! A vehicle's next job starts where its last one ended, so a way's costs depend
//! on what its vehicles did before. The valves come in the plan's order, and each
//! way is costed from where its vehicles are at that point of the plan: if that
//! is after an earlier job of the plan, that job enables the way's first method
//! of the vehicle. Each such place of a vehicle is a resource of one unit that
//! every way leaving from it consumes, and which limits those ways to no quality
//! when overdrawn: a vehicle cannot leave one place twice. So every alternative
//! of the tree is a plan whose costs are what its vehicles would really spend,
//! and the plan's own alternative is among them. When the plan is proven least,
//! the other lifts are costed over the first transfer that can be done, not the
//! cheapest: they cannot beat the plan either way.

use std::fmt::Write;

use super::jobs::{Fleet, Job, Pick, Place, Way, WayKind};
use super::search::FleetPlan;

/// The root's label.
pub const ROOT: &str = "turn_every_valve";

/// A way's label: `alone-UAV`, `ride-UAV-UGV` or `lift-UAV-UGV`.
pub fn way_label(fleet: &Fleet, way: Way) -> String {
    let mut s = format!("{}-{}", way.kind.name(), fleet.vehicle(way.uav).name);
    if let Some(g) = way.ugv {
        s.push('-');
        s.push_str(&fleet.vehicle(g).name);
    }
    s
}

/// A job's method label for its `i`th step.
pub fn method_label(fleet: &Fleet, job: &Job, i: usize) -> String {
    format!("{}/{}/{}", fleet.valves()[job.valve].name, way_label(fleet, job.way), job.steps[i].step)
}

/// Where a vehicle leaves from, as a resource label: `VEHICLE@start` or `VEHICLE@VALVE`.
fn place_label(fleet: &Fleet, vehicle: usize, place: Place) -> String {
    match place {
        Place::Start => format!("{}@start", fleet.vehicle(vehicle).name),
        Place::Valve(k) => format!("{}@{}", fleet.vehicle(vehicle).name, fleet.valves()[k].name),
    }
}

fn quoted(s: &str) -> String {
    format!("{s:?}")
}

fn list(items: &[String]) -> String {
    let q: Vec<String> = items.iter().map(|s| quoted(s)).collect();
    format!("[{}]", q.join(", "))
}

/// The mission in the native TÆMS format (parse it with `taems::format::parse_toml`).
pub fn mission_toml(fleet: &Fleet, plan: &FleetPlan) -> String {
    // Per vehicle: where it is before each job of the plan, and which plan job left it there.
    let n = fleet.scenario.vehicles.len();
    let mut places = vec![Place::Start; n];
    let mut left_by: Vec<Option<usize>> = vec![None; n];
    let all_ways = fleet.ways();
    let mut contexts = Vec::new();
    for (k, planned) in plan.jobs.iter().enumerate() {
        contexts.push((places.clone(), left_by.clone()));
        for x in std::iter::once(planned.way.uav).chain(planned.way.ugv) {
            places[x] = Place::Valve(planned.valve);
            left_by[x] = Some(k);
        }
    }
    let keys: Vec<_> = plan
        .jobs
        .iter()
        .zip(&contexts)
        .flat_map(|(planned, (places, _))| all_ways.iter().map(move |&w| (planned.valve, w, places[w.uav], w.ugv.map(|g| places[g]))))
        .collect();
    // A proven plan beats every other alternative whatever they cost, so those are
    // costed with a transfer that can be done, not searched for the cheapest one.
    let pick = if plan.proven { Pick::AnyFeasible } else { Pick::Cheapest };
    fleet.cost_all(&keys, pick);
    let mut ways_of: Vec<(usize, Vec<(Job, Vec<(usize, usize)>)>)> = Vec::new();
    for (planned, (places, left_by)) in plan.jobs.iter().zip(&contexts) {
        let mut alternatives = Vec::new();
        // The plan's own way first: ties go to it.
        let mut ways = vec![planned.way];
        ways.extend(all_ways.iter().copied().filter(|w| *w != planned.way));
        for way in ways {
            let job = if way == planned.way {
                Some((**planned).clone())
            } else {
                let (uav_at, ugv_at) = (places[way.uav], way.ugv.map(|g| places[g]));
                let job = if pick == Pick::AnyFeasible { fleet.feasible(planned.valve, way, uav_at, ugv_at) } else { fleet.cheapest(planned.valve, way, uav_at, ugv_at) };
                job.map(|j| (*j).clone())
            };
            let Some(job) = job else { continue };
            // (vehicle, plan job that left it where this way starts it)
            let after: Vec<(usize, usize)> = std::iter::once(way.uav).chain(way.ugv).filter_map(|x| left_by[x].map(|j| (x, j))).collect();
            alternatives.push((job, after));
        }
        ways_of.push((planned.valve, alternatives));
    }

    let mut s = String::new();
    let _ = writeln!(s, "# The fleet mission for scenario `{}`, generated by `companion plan --emit-mission`.", fleet.scenario.name);
    let _ = writeln!(s, "# Every valve is needed; each is a q_max over the ways that can reach it, costed from");
    let _ = writeln!(s, "# where the plan leaves its vehicles (see the companion's fleet module). The plan found:");
    let _ = writeln!(s, "# energy {:.3}, makespan {:.1} s{}.", plan.energy, plan.makespan_s, if plan.proven { ", proven least" } else { "" });
    let agents: Vec<String> = fleet.scenario.vehicles.iter().map(|v| v.name.clone()).filter(|name| ways_of.iter().any(|(_, alts)| alts.iter().any(|(j, _)| j.steps.iter().any(|st| fleet.vehicle(st.vehicle).name == *name)))).collect();
    let _ = writeln!(s, "mission = {}", quoted(&format!("fleet_{}", fleet.scenario.name)));
    let _ = writeln!(s, "agents = {}", list(&agents));
    let _ = writeln!(s, "root = {}\n", quoted(ROOT));
    let valves: Vec<String> = ways_of.iter().map(|(v, _)| fleet.valves()[*v].name.clone()).collect();
    let _ = writeln!(s, "[[task]]\nlabel = {}\nname = \"Turn every valve\"\nqaf = \"q_sum_all\"\nsubtasks = {}\n", quoted(ROOT), list(&valves));

    let mut nles = String::new();
    let mut resources: Vec<String> = Vec::new();
    for (valve, alternatives) in &ways_of {
        let vname = &fleet.valves()[*valve].name;
        let labels: Vec<String> = alternatives.iter().map(|(j, _)| format!("{vname}/{}", way_label(fleet, j.way))).collect();
        let _ = writeln!(s, "# ---- valve {vname} ----");
        let _ = writeln!(s, "[[task]]\nlabel = {}\nname = {}\nqaf = \"q_max\"\nsubtasks = {}\n", quoted(vname), quoted(&format!("Reach, grip and turn valve {vname}")), list(&labels));
        for ((job, after), way) in alternatives.iter().zip(&labels) {
            let methods: Vec<String> = (0..job.steps.len()).map(|i| method_label(fleet, job, i)).collect();
            let _ = writeln!(s, "[[task]]\nlabel = {}\nname = {}\nqaf = \"q_min\"\nsubtasks = {}\n", quoted(way), quoted(&describe_way(fleet, job)), list(&methods));
            for (i, st) in job.steps.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "[[method]]\nlabel = {}\nagent = {}\nquality = 1\nduration_s = {}\ncost = {}\n",
                    quoted(&methods[i]),
                    quoted(&fleet.vehicle(st.vehicle).name),
                    st.duration_s,
                    st.energy
                );
            }
            for &(a, b) in &job.enables {
                let _ = writeln!(nles, "[[nle]]\nlabel = {}\nkind = \"enables\"\nfrom = {}\nto = {}\n", quoted(&format!("{}>{}", methods[a], job.steps[b].step)), quoted(&methods[a]), quoted(&methods[b]));
            }
            for x in std::iter::once(job.way.uav).chain(job.way.ugv) {
                let Some(first) = job.steps.iter().position(|st| st.vehicle == x) else { continue };
                let at = if x == job.way.uav { job.from.0 } else { job.from.1.unwrap_or(Place::Start) };
                let place = place_label(fleet, x, at);
                if !resources.contains(&place) {
                    resources.push(place.clone());
                }
                let _ = writeln!(nles, "[[nle]]\nlabel = {}\nkind = \"consumes\"\nfrom = {}\nto = {}\namount = 1\nmodel = \"duration_independent\"\n", quoted(&format!("{}@uses", methods[first])), quoted(&methods[first]), quoted(&place));
                let _ = writeln!(nles, "[[nle]]\nlabel = {}\nkind = \"limits\"\nfrom = {}\nto = {}\nquality_power = 1\n", quoted(&format!("{place}>{way}")), quoted(&place), quoted(way));
                if let Some(&(_, j)) = after.iter().find(|(v, _)| *v == x) {
                    let before = &plan.jobs[j];
                    if let Some(last) = before.steps.iter().rposition(|st| st.vehicle == x) {
                        let from = method_label(fleet, before, last);
                        let _ = writeln!(nles, "[[nle]]\nlabel = {}\nkind = \"enables\"\nfrom = {}\nto = {}\n", quoted(&format!("{from}>{}", methods[first])), quoted(&from), quoted(&methods[first]));
                    }
                }
            }
        }
    }
    let _ = writeln!(s, "# ---- where each vehicle leaves from: it can leave each place once ----");
    for r in &resources {
        let _ = writeln!(s, "[[resource]]\nlabel = {}\nkind = \"consumable\"\nstate = 1\ndepleted_at = -0.5\n", quoted(r));
    }
    s.push_str("# ---- relationships ----\n");
    s.push_str(&nles);
    s
}

/// A way in words, for the task's name.
fn describe_way(fleet: &Fleet, job: &Job) -> String {
    let uav = &fleet.vehicle(job.way.uav).name;
    let ugv = job.way.ugv.map(|g| fleet.vehicle(g).name.clone()).unwrap_or_default();
    let valve = &fleet.valves()[job.valve].name;
    match job.way.kind {
        WayKind::Alone => format!("{uav} flies to valve {valve} alone"),
        WayKind::Ride => format!("{uav} rides {ugv} to valve {valve}"),
        WayKind::Lift => {
            let over = job.geometry.lift.as_ref().map(|l| format!(" over {}", l.obstacle)).unwrap_or_default();
            format!("{uav} rides {ugv} and lifts it{over} to valve {valve}")
        }
    }
}
