//! The classic textual TÆMS format (`spec_*` objects), read into the same model.

use super::draft::{Draft, DraftNle, DraftNode, DraftOutcome, DraftResource, Located};
use super::error::{ParseError, Pos};
use super::sexp::{read_all, Sexp};
use crate::distribution::Distribution;
use crate::model::{Powers, Tree, UseModel};
use crate::qaf::Qaf;

/// Objects of the classic format this crate reads as information only.
const SKIPPED_OBJECTS: &[&str] = &[
    "spec_commitment",
    "spec_nonlocal_commitment",
    "spec_schedule",
    "spec_mlc_schedule",
    "spec_evaluation_criteria",
    "spec_attributes",
    "spec_precedence_precondition",
    "spec_earlieststarttime_precondition",
    "spec_version",
    "spec_excludes",
];

struct Reader<'a> {
    file: &'a str,
}

/// One `(attribute value...)` pair of an object.
struct Attr<'s> {
    name: &'s str,
    pos: Pos,
    values: &'s [Sexp],
}

impl<'a> Reader<'a> {
    fn err(&self, pos: Pos, msg: impl Into<String>, node: Option<&str>) -> ParseError {
        ParseError::new(self.file, pos, msg, node)
    }

    fn attrs<'s>(&self, items: &'s [Sexp], node: Option<&str>) -> Result<Vec<Attr<'s>>, ParseError> {
        items
            .iter()
            .map(|s| match s {
                Sexp::List { items, pos } => match items.first() {
                    Some(Sexp::Atom { text, .. }) => Ok(Attr { name: text.as_str(), pos: *pos, values: &items[1..] }),
                    _ => Err(self.err(*pos, "expected `(attribute value...)`", node)),
                },
                Sexp::Atom { text, pos } => Err(self.err(*pos, format!("expected `(attribute value...)`, found `{text}`"), node)),
            })
            .collect()
    }

    fn atoms(&self, a: &Attr<'_>, node: Option<&str>) -> Result<Vec<Located>, ParseError> {
        a.values
            .iter()
            .map(|v| match v {
                Sexp::Atom { text, pos } => Ok(Located { text: text.clone(), pos: *pos }),
                Sexp::List { pos, .. } => Err(self.err(*pos, format!("`{}` expects words, found a list", a.name), node)),
            })
            .collect()
    }

    fn one(&self, a: &Attr<'_>, node: Option<&str>) -> Result<Located, ParseError> {
        let mut v = self.atoms(a, node)?;
        if v.len() != 1 {
            return Err(self.err(a.pos, format!("`{}` expects one value, found {}", a.name, v.len()), node));
        }
        Ok(v.remove(0))
    }

    fn number(&self, a: &Attr<'_>, node: Option<&str>) -> Result<f64, ParseError> {
        let v = self.one(a, node)?;
        parse_number(&v.text).ok_or_else(|| self.err(v.pos, format!("`{}` expects a number, found `{}`", a.name, v.text), node))
    }

    fn dist(&self, a: &Attr<'_>, node: Option<&str>) -> Result<Distribution, ParseError> {
        let words = self.atoms(a, node)?;
        let mut nums = Vec::with_capacity(words.len());
        for w in &words {
            nums.push(parse_number(&w.text).ok_or_else(|| self.err(w.pos, format!("`{}` expects numbers, found `{}`", a.name, w.text), node))?);
        }
        let r = match nums.as_slice() {
            [] => return Err(self.err(a.pos, format!("`{}` is empty", a.name), node)),
            [v] => Ok(Distribution::point(*v)),
            _ if nums.len() % 2 == 1 => return Err(self.err(a.pos, format!("`{}` needs value/probability pairs", a.name), node)),
            _ => Distribution::new(nums.chunks(2).map(|c| (c[0], c[1])).collect()),
        };
        r.map_err(|e| self.err(a.pos, format!("`{}`: {e}", a.name), node))
    }

    fn label(&self, attrs: &[Attr<'_>], kind: &str, pos: Pos) -> Result<Located, ParseError> {
        match attrs.iter().find(|a| a.name == "label") {
            Some(a) => self.one(a, None),
            None => Err(self.err(pos, format!("{kind} without a label"), None)),
        }
    }
}

fn parse_number(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Parses the classic textual format; `file` names the source in errors.
pub fn parse_textual(file: &str, src: &str) -> Result<Tree, ParseError> {
    let r = Reader { file };
    let mut draft = Draft::default();
    for obj in read_all(file, src)? {
        let Sexp::List { items, pos } = &obj else { continue };
        let Some(Sexp::Atom { text: kind, .. }) = items.first() else {
            return Err(r.err(*pos, "expected a `spec_...` keyword", None));
        };
        let attrs = r.attrs(&items[1..], None)?;
        match kind.as_str() {
            "spec_agent" => draft.agents.push(r.label(&attrs, kind, *pos)?),
            "spec_task_group" | "spec_task" => {
                draft.nodes.push(read_node(&r, &attrs, kind, *pos, false)?);
            }
            "spec_method" => draft.nodes.push(read_node(&r, &attrs, kind, *pos, true)?),
            "spec_enables" | "spec_disables" | "spec_facilitates" | "spec_hinders" | "spec_consumes"
            | "spec_uses" | "spec_produces" | "spec_limits" => draft.nles.push(read_nle(&r, &attrs, kind, *pos)?),
            "spec_consumable_resource" | "spec_non_consumable_resource" => {
                draft.resources.push(read_resource(&r, &attrs, kind, *pos)?)
            }
            k if SKIPPED_OBJECTS.contains(&k) => {
                tracing::warn!("{file}:{}:{}: `{k}` is not used and was skipped", pos.line, pos.column);
            }
            other => return Err(r.err(*pos, format!("unknown object `{other}`"), None)),
        }
    }
    draft.build(file)
}

fn read_node(r: &Reader<'_>, attrs: &[Attr<'_>], kind: &str, pos: Pos, is_method: bool) -> Result<DraftNode, ParseError> {
    let label = r.label(attrs, kind, pos)?;
    let node = Some(label.text.as_str());
    let mut n = DraftNode { group: kind == "spec_task_group", is_method, ..DraftNode::default() };
    for a in attrs {
        match a.name {
            "label" => {}
            "name" => n.name = Some(r.one(a, node)?.text),
            "agent" => n.agents = r.atoms(a, node)?,
            "supertasks" => n.supertasks = r.atoms(a, node)?,
            "subtasks" => n.subtasks = r.atoms(a, node)?,
            "qaf" => {
                let q = r.one(a, node)?;
                let qaf = Qaf::parse(&q.text).ok_or_else(|| r.err(q.pos, format!("unknown QAF `{}`", q.text), node))?;
                n.qaf = Some((qaf, q.pos));
            }
            "earliest_start_time" => n.earliest_start_s = Some(r.number(a, node)?),
            "deadline" => n.deadline_s = Some(r.number(a, node)?),
            "weighting_factor" | "weight" => n.weight = Some(r.number(a, node)?),
            "outcomes" if is_method => {
                for o in a.values {
                    let Sexp::List { items, pos } = o else {
                        return Err(r.err(o.pos(), "expected `(outcome_name (density p) ...)`", node));
                    };
                    let Some(Sexp::Atom { text: oname, .. }) = items.first() else {
                        return Err(r.err(*pos, "outcome without a name", node));
                    };
                    let oattrs = r.attrs(&items[1..], node)?;
                    n.outcomes.push(read_outcome(r, &oattrs, oname, node)?);
                }
            }
            "outcome" if is_method => {
                let oattrs = r.attrs(a.values, node)?;
                n.outcomes.push(read_outcome(r, &oattrs, "default", node)?);
            }
            other => tracing::debug!("{}:{}:{}: attribute `{other}` ignored", r.file, a.pos.line, a.pos.column),
        }
    }
    if is_method && n.agents.is_empty() {
        return Err(r.err(label.pos, "method without an agent", node));
    }
    if !is_method {
        // Tasks may name the agents that share them; only methods are executed by one.
        n.agents.clear();
    }
    n.label = label;
    Ok(n)
}

fn read_outcome(r: &Reader<'_>, attrs: &[Attr<'_>], name: &str, node: Option<&str>) -> Result<DraftOutcome, ParseError> {
    let mut o = DraftOutcome {
        name: name.to_string(),
        density: 1.0,
        quality: Distribution::point(1.0),
        duration_s: Distribution::point(0.0),
        cost: Distribution::point(0.0),
    };
    for a in attrs {
        match a.name {
            "density" => o.density = r.number(a, node)?,
            "quality_distribution" => o.quality = r.dist(a, node)?,
            "duration_distribution" => o.duration_s = r.dist(a, node)?,
            "cost_distribution" => o.cost = r.dist(a, node)?,
            other => return Err(r.err(a.pos, format!("unknown outcome attribute `{other}`"), node)),
        }
    }
    Ok(o)
}

fn read_nle(r: &Reader<'_>, attrs: &[Attr<'_>], kind: &str, pos: Pos) -> Result<DraftNle, ParseError> {
    let label = r.label(attrs, kind, pos)?;
    let node = Some(label.text.as_str());
    let short = kind.trim_start_matches("spec_");
    let mut e = DraftNle {
        label: label.clone(),
        kind: short.to_string(),
        from: Located { text: String::new(), pos },
        to: Located { text: String::new(), pos },
        from_outcome: None,
        delay_s: Distribution::point(0.0),
        powers: Powers::default(),
        amount: Distribution::point(0.0),
        model: UseModel::PerTimeUnit,
    };
    let (mut has_from, mut has_to) = (false, false);
    for a in attrs {
        match a.name {
            "label" | "agent" => {}
            "from" => {
                e.from = r.one(a, node)?;
                has_from = true;
            }
            "to" => {
                e.to = r.one(a, node)?;
                has_to = true;
            }
            "from_outcome" => e.from_outcome = Some(r.one(a, node)?),
            "delay" => e.delay_s = r.dist(a, node)?,
            "quality_power" => e.powers.quality = r.dist(a, node)?,
            "duration_power" => e.powers.duration = r.dist(a, node)?,
            "cost_power" => e.powers.cost = r.dist(a, node)?,
            "consumes" | "produces" | "uses" | "amount" => e.amount = r.dist(a, node)?,
            "model" => {
                let m = r.one(a, node)?;
                e.model = match m.text.as_str() {
                    "per_time_unit" => UseModel::PerTimeUnit,
                    "duration_independent" => UseModel::DurationIndependent,
                    other => return Err(r.err(m.pos, format!("unknown model `{other}`"), node)),
                };
            }
            other => tracing::debug!("{}:{}:{}: attribute `{other}` ignored", r.file, a.pos.line, a.pos.column),
        }
    }
    if !has_from || !has_to {
        return Err(r.err(pos, format!("{kind} needs `from` and `to`"), node));
    }
    Ok(e)
}

fn read_resource(r: &Reader<'_>, attrs: &[Attr<'_>], kind: &str, pos: Pos) -> Result<DraftResource, ParseError> {
    let label = r.label(attrs, kind, pos)?;
    let node = Some(label.text.as_str());
    let mut res = DraftResource {
        label: label.clone(),
        consumable: kind == "spec_consumable_resource",
        state: 0.0,
        depleted_at: 0.0,
        overloaded_at: f64::MAX,
    };
    for a in attrs {
        match a.name {
            "state" => res.state = r.number(a, node)?,
            "depleted_at" => res.depleted_at = r.number(a, node)?,
            "overloaded_at" => res.overloaded_at = r.number(a, node)?,
            _ => {}
        }
    }
    Ok(res)
}
