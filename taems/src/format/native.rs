//! The native TOML format: reads well and maps one-to-one onto the model.
//!
//! ```toml
//! mission = "valve"            # optional; the root's label otherwise
//! agents = ["uav", "ugv"]      # optional; taken from the methods otherwise
//!
//! [[task]]
//! label = "valve"
//! qaf = "q_max"
//! subtasks = ["fly", "drive"]
//!
//! [[method]]
//! label = "fly"
//! name = "Fly to the valve"
//! agent = "uav"                # or a list: several agents able to do it
//! quality = 10                 # one outcome: a number or [[value, probability], ...]
//! duration_s = [[20, 0.5], [30, 0.5]]
//! cost = 3
//!
//! [[nle]]
//! label = "e1"
//! kind = "enables"
//! from = "drive"
//! to = "fly"
//! delay_s = 1
//! ```

use super::draft::{Draft, DraftNle, DraftNode, DraftOutcome, DraftResource, Located};
use super::error::{LineIndex, ParseError, Pos};
use crate::distribution::Distribution;
use crate::model::{Endpoint, NleKind, NodeKind, Powers, Tree, UseModel};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use toml::Spanned;

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mission: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    root: Option<Spanned<String>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    agents: Vec<Spanned<String>>,
    #[serde(default, rename = "task", skip_serializing_if = "Vec::is_empty")]
    tasks: Vec<TaskSpec>,
    #[serde(default, rename = "method", skip_serializing_if = "Vec::is_empty")]
    methods: Vec<MethodSpec>,
    #[serde(default, rename = "nle", skip_serializing_if = "Vec::is_empty")]
    nles: Vec<NleSpec>,
    #[serde(default, rename = "resource", skip_serializing_if = "Vec::is_empty")]
    resources: Vec<ResourceSpec>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskSpec {
    label: Spanned<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    qaf: Spanned<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    subtasks: Vec<Spanned<String>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    supertasks: Vec<Spanned<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    earliest_start_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    deadline_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    weight: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum DistSpec {
    Value(f64),
    Pairs(Vec<(f64, f64)>),
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MethodSpec {
    label: Spanned<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    agent: Option<Spanned<OneOrMany>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    qaf: Option<Spanned<String>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    supertasks: Vec<Spanned<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    earliest_start_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    deadline_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    weight: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    quality: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duration_s: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cost: Option<Spanned<DistSpec>>,
    #[serde(default, rename = "outcome", skip_serializing_if = "Vec::is_empty")]
    outcomes: Vec<OutcomeSpec>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct OutcomeSpec {
    name: String,
    density: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    quality: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duration_s: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cost: Option<Spanned<DistSpec>>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NleSpec {
    label: Spanned<String>,
    kind: String,
    from: Spanned<String>,
    to: Spanned<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    from_outcome: Option<Spanned<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    delay_s: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    quality_power: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duration_power: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cost_power: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    amount: Option<Spanned<DistSpec>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    model: Option<Spanned<String>>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ResourceSpec {
    label: Spanned<String>,
    #[serde(default = "consumable")]
    kind: String,
    state: f64,
    #[serde(default)]
    depleted_at: f64,
    #[serde(default = "no_overload")]
    overloaded_at: f64,
}

fn consumable() -> String {
    "consumable".into()
}
fn no_overload() -> f64 {
    f64::MAX
}

struct Reader<'a> {
    file: &'a str,
    lines: LineIndex<'a>,
}

impl Reader<'_> {
    fn pos(&self, span: Range<usize>) -> Pos {
        self.lines.pos(span.start)
    }
    fn loc(&self, s: &Spanned<String>) -> Located {
        Located { text: s.get_ref().clone(), pos: self.pos(s.span()) }
    }
    fn dist(&self, d: &Option<Spanned<DistSpec>>, default: f64, node: &str) -> Result<Distribution, ParseError> {
        let Some(d) = d else { return Ok(Distribution::point(default)) };
        let r = match d.get_ref() {
            DistSpec::Value(v) if v.is_finite() => Ok(Distribution::point(*v)),
            DistSpec::Value(v) => Err(format!("invalid number {v}")),
            DistSpec::Pairs(p) => Distribution::new(p.clone()).map_err(|e| e.to_string()),
        };
        r.map_err(|m| ParseError::new(self.file, self.pos(d.span()), m, Some(node)))
    }
}

/// Parses the native TOML format; `file` names the source in errors.
pub fn parse_toml(file: &str, src: &str) -> Result<Tree, ParseError> {
    let parsed: File = toml::from_str(src).map_err(|e| {
        let pos = e.span().map(|s| Pos::of_offset(src, s.start)).unwrap_or(Pos { line: 1, column: 1 });
        ParseError::new(file, pos, e.message(), None)
    })?;
    let r = Reader { file, lines: LineIndex::new(src) };
    let mut draft = Draft { mission: parsed.mission.clone(), agents: parsed.agents.iter().map(|a| r.loc(a)).collect(), ..Draft::default() };
    let root = parsed.root.as_ref().map(|s| r.loc(s));
    for t in &parsed.tasks {
        let label = r.loc(&t.label);
        let qaf = crate::qaf::Qaf::parse(t.qaf.get_ref()).ok_or_else(|| {
            ParseError::new(file, r.pos(t.qaf.span()), format!("unknown QAF `{}`", t.qaf.get_ref()), Some(&label.text))
        })?;
        draft.nodes.push(DraftNode {
            group: root.as_ref().is_some_and(|g| g.text == label.text),
            label,
            is_method: false,
            name: t.name.clone(),
            supertasks: t.supertasks.iter().map(|s| r.loc(s)).collect(),
            subtasks: t.subtasks.iter().map(|s| r.loc(s)).collect(),
            qaf: Some((qaf, r.pos(t.qaf.span()))),
            earliest_start_s: t.earliest_start_s,
            deadline_s: t.deadline_s,
            weight: t.weight,
            ..DraftNode::default()
        });
    }
    for m in &parsed.methods {
        let label = r.loc(&m.label);
        let agents = match &m.agent {
            None => Vec::new(),
            Some(a) => {
                let pos = r.pos(a.span());
                let names = match a.get_ref() {
                    OneOrMany::One(s) => vec![s.clone()],
                    OneOrMany::Many(v) => v.clone(),
                };
                names.into_iter().map(|text| Located { text, pos }).collect()
            }
        };
        let qaf = match &m.qaf {
            Some(q) => Some((crate::qaf::Qaf::parse(q.get_ref()).unwrap_or(crate::qaf::Qaf::Min), r.pos(q.span()))),
            None => None,
        };
        let mut outcomes = Vec::new();
        let shorthand = m.quality.is_some() || m.duration_s.is_some() || m.cost.is_some();
        if shorthand && !m.outcomes.is_empty() {
            return Err(ParseError::new(file, label.pos, "give either quality/duration_s/cost or [[method.outcome]], not both", Some(&label.text)));
        }
        if shorthand || m.outcomes.is_empty() {
            outcomes.push(DraftOutcome {
                name: "default".into(),
                density: 1.0,
                quality: r.dist(&m.quality, 1.0, &label.text)?,
                duration_s: r.dist(&m.duration_s, 0.0, &label.text)?,
                cost: r.dist(&m.cost, 0.0, &label.text)?,
            });
        }
        for o in &m.outcomes {
            outcomes.push(DraftOutcome {
                name: o.name.clone(),
                density: o.density,
                quality: r.dist(&o.quality, 1.0, &label.text)?,
                duration_s: r.dist(&o.duration_s, 0.0, &label.text)?,
                cost: r.dist(&o.cost, 0.0, &label.text)?,
            });
        }
        draft.nodes.push(DraftNode {
            group: root.as_ref().is_some_and(|g| g.text == label.text),
            label,
            is_method: true,
            name: m.name.clone(),
            supertasks: m.supertasks.iter().map(|s| r.loc(s)).collect(),
            agents,
            qaf,
            outcomes,
            earliest_start_s: m.earliest_start_s,
            deadline_s: m.deadline_s,
            weight: m.weight,
            ..DraftNode::default()
        });
    }
    if let Some(g) = &root {
        if !draft.nodes.iter().any(|n| n.label.text == g.text) {
            return Err(ParseError::new(file, g.pos, format!("unknown root `{}`", g.text), None));
        }
    }
    for e in &parsed.nles {
        let label = r.loc(&e.label);
        let model = match e.model.as_ref().map(|m| m.get_ref().as_str()) {
            None | Some("per_time_unit") => UseModel::PerTimeUnit,
            Some("duration_independent") => UseModel::DurationIndependent,
            Some(other) => {
                let pos = r.pos(e.model.as_ref().map(|m| m.span()).unwrap_or(0..0));
                return Err(ParseError::new(file, pos, format!("unknown model `{other}`"), Some(&label.text)));
            }
        };
        draft.nles.push(DraftNle {
            kind: e.kind.clone(),
            from: r.loc(&e.from),
            to: r.loc(&e.to),
            from_outcome: e.from_outcome.as_ref().map(|o| r.loc(o)),
            delay_s: r.dist(&e.delay_s, 0.0, &label.text)?,
            powers: Powers {
                quality: r.dist(&e.quality_power, 0.0, &label.text)?,
                duration: r.dist(&e.duration_power, 0.0, &label.text)?,
                cost: r.dist(&e.cost_power, 0.0, &label.text)?,
            },
            amount: r.dist(&e.amount, 0.0, &label.text)?,
            model,
            label,
        });
    }
    for res in &parsed.resources {
        let label = r.loc(&res.label);
        let consumable = match res.kind.as_str() {
            "consumable" => true,
            "non_consumable" => false,
            other => return Err(ParseError::new(file, label.pos, format!("unknown resource kind `{other}`"), Some(&label.text))),
        };
        draft.resources.push(DraftResource {
            label,
            consumable,
            state: res.state,
            depleted_at: res.depleted_at,
            overloaded_at: res.overloaded_at,
        });
    }
    draft.build(file)
}

fn spanned<T>(v: T) -> Spanned<T> {
    Spanned::new(0..0, v)
}

fn dist_spec(d: &Distribution, default: f64) -> Option<Spanned<DistSpec>> {
    match d.points() {
        [(v, _)] if *v == default => None,
        [(v, _)] => Some(spanned(DistSpec::Value(*v))),
        pts => Some(spanned(DistSpec::Pairs(pts.to_vec()))),
    }
}

/// Writes a tree in the native TOML format (parsing the result gives an equal tree).
pub fn to_toml(tree: &Tree) -> String {
    let label = |id: &crate::model::NodeId| spanned(tree.label(*id).to_string());
    let name_of = |n: &crate::model::Node| (n.name != n.label).then(|| n.name.clone());
    let weight_of = |n: &crate::model::Node| (n.weight != 1.0).then_some(n.weight);
    let mut file = File {
        mission: Some(tree.mission.clone()),
        root: Some(spanned(tree.label(tree.root).to_string())),
        agents: tree.agents.iter().cloned().map(spanned).collect(),
        tasks: Vec::new(),
        methods: Vec::new(),
        nles: Vec::new(),
        resources: Vec::new(),
    };
    for n in &tree.nodes {
        match &n.kind {
            NodeKind::Task(t) => file.tasks.push(TaskSpec {
                label: spanned(n.label.clone()),
                name: name_of(n),
                qaf: spanned(t.qaf.name().to_string()),
                subtasks: t.subtasks.iter().map(label).collect(),
                supertasks: Vec::new(),
                earliest_start_s: n.earliest_start_s,
                deadline_s: n.deadline_s,
                weight: weight_of(n),
            }),
            NodeKind::Method(m) => {
                let single = m.outcomes.len() == 1 && m.outcomes[0].name == "default";
                let agent = if m.agents.len() == 1 { OneOrMany::One(m.agents[0].clone()) } else { OneOrMany::Many(m.agents.clone()) };
                let mut spec = MethodSpec {
                    label: spanned(n.label.clone()),
                    name: name_of(n),
                    agent: Some(spanned(agent)),
                    qaf: None,
                    supertasks: Vec::new(),
                    earliest_start_s: n.earliest_start_s,
                    deadline_s: n.deadline_s,
                    weight: weight_of(n),
                    quality: None,
                    duration_s: None,
                    cost: None,
                    outcomes: Vec::new(),
                };
                if single {
                    let o = &m.outcomes[0];
                    spec.quality = dist_spec(&o.quality, 1.0);
                    spec.duration_s = dist_spec(&o.duration_s, 0.0);
                    spec.cost = dist_spec(&o.cost, 0.0);
                    if spec.quality.is_none() && spec.duration_s.is_none() && spec.cost.is_none() {
                        spec.quality = Some(spanned(DistSpec::Value(1.0)));
                    }
                } else {
                    spec.outcomes = m
                        .outcomes
                        .iter()
                        .map(|o| OutcomeSpec {
                            name: o.name.clone(),
                            density: o.density,
                            quality: Some(spanned(DistSpec::Pairs(o.quality.points().to_vec()))),
                            duration_s: Some(spanned(DistSpec::Pairs(o.duration_s.points().to_vec()))),
                            cost: Some(spanned(DistSpec::Pairs(o.cost.points().to_vec()))),
                        })
                        .collect();
                }
                file.methods.push(spec);
            }
        }
    }
    let endpoint = |e: &Endpoint| match e {
        Endpoint::Node(id) => tree.label(*id).to_string(),
        Endpoint::Resource(i) => tree.resources[*i].label.clone(),
    };
    for e in &tree.nles {
        let (powers, amount, model) = match &e.kind {
            NleKind::Facilitates(p) | NleKind::Hinders(p) | NleKind::Limits(p) => (Some(p), None, None),
            NleKind::Consumes(u) | NleKind::Produces(u) => (None, Some(&u.amount), Some(u.model)),
            NleKind::Enables | NleKind::Disables => (None, None, None),
        };
        file.nles.push(NleSpec {
            label: spanned(e.label.clone()),
            kind: e.kind.name().to_string(),
            from: spanned(endpoint(&e.from)),
            to: spanned(endpoint(&e.to)),
            from_outcome: e.from_outcome.clone().map(spanned),
            delay_s: dist_spec(&e.delay_s, 0.0),
            quality_power: powers.and_then(|p| dist_spec(&p.quality, 0.0)),
            duration_power: powers.and_then(|p| dist_spec(&p.duration, 0.0)),
            cost_power: powers.and_then(|p| dist_spec(&p.cost, 0.0)),
            amount: amount.and_then(|a| dist_spec(a, 0.0)),
            model: model.map(|m| {
                spanned(match m {
                    UseModel::PerTimeUnit => "per_time_unit".to_string(),
                    UseModel::DurationIndependent => "duration_independent".to_string(),
                })
            }),
        });
    }
    for res in &tree.resources {
        file.resources.push(ResourceSpec {
            label: spanned(res.label.clone()),
            kind: if res.consumable { "consumable" } else { "non_consumable" }.into(),
            state: res.state,
            depleted_at: res.depleted_at,
            overloaded_at: res.overloaded_at,
        });
    }
    toml::to_string(&file).unwrap_or_else(|e| format!("# could not write the tree: {e}\n"))
}
