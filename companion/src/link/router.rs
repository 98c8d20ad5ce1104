//! MAVLink routing between links, without I/O (the rules of the MAVLink routing guide).
//!
//! Broadcasts go to every other link; a message addressed to a system (and
//! component) goes only to the links where that system was seen; nothing goes
//! back to the link it came from; frames are never modified.

use std::collections::HashMap;

/// Index of a link inside a hub.
pub type LinkId = usize;

/// Who a message is for, as far as routing cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// No target fields, target system 0, or an id the dialect does not know.
    Broadcast,
    /// A system (component 0 = all of its components).
    System { system_id: u8, component_id: u8 },
}

impl Target {
    /// From a message's target fields.
    pub fn of<M: mavlink::Message>(msg: &M) -> Target {
        match msg.target_system_id() {
            None | Some(0) => Target::Broadcast,
            Some(system_id) => Target::System { system_id, component_id: msg.target_component_id().unwrap_or(0) },
        }
    }
}

/// Learned routes: which links each (system, component) was heard on.
#[derive(Debug, Default)]
pub struct Router {
    seen: HashMap<(u8, u8), Vec<LinkId>>,
}

impl Router {
    pub fn new() -> Self {
        Router::default()
    }

    /// Records that `(system_id, component_id)` talks on `link`.
    pub fn learn(&mut self, link: LinkId, system_id: u8, component_id: u8) {
        let links = self.seen.entry((system_id, component_id)).or_default();
        if !links.contains(&link) {
            links.push(link);
        }
    }

    /// Forgets every route of a system (e.g. after it rebooted).
    pub fn forget_system(&mut self, system_id: u8) {
        self.seen.retain(|(s, _), _| *s != system_id);
    }

    /// Whether any link has heard this system.
    pub fn knows(&self, system_id: u8) -> bool {
        self.seen.keys().any(|(s, _)| *s == system_id)
    }

    /// The links a frame from `source` (None = this program) addressed to
    /// `target` must go to, out of `links` (all link ids).
    pub fn destinations(&self, source: Option<LinkId>, target: Target, links: &[LinkId]) -> Vec<LinkId> {
        let mut out: Vec<LinkId> = match target {
            Target::Broadcast => links.to_vec(),
            Target::System { system_id, component_id } => {
                let mut v = Vec::new();
                for ((s, c), seen_on) in &self.seen {
                    if *s == system_id && (component_id == 0 || *c == component_id) {
                        for l in seen_on {
                            if !v.contains(l) {
                                v.push(*l);
                            }
                        }
                    }
                }
                if v.is_empty() {
                    // The spec forwards to where the *system* was seen when the component
                    // is unknown (a component may talk through its autopilot).
                    for ((s, _), seen_on) in &self.seen {
                        if *s == system_id {
                            for l in seen_on {
                                if !v.contains(l) {
                                    v.push(*l);
                                }
                            }
                        }
                    }
                }
                v.retain(|l| links.contains(l));
                v
            }
        };
        if let Some(src) = source {
            out.retain(|l| *l != src);
        }
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn broadcast_goes_everywhere_but_home() {
        let r = Router::new();
        assert_eq!(r.destinations(Some(1), Target::Broadcast, &[0, 1, 2]), vec![0, 2]);
        assert_eq!(r.destinations(None, Target::Broadcast, &[0, 1, 2]), vec![0, 1, 2]);
    }

    #[test]
    fn addressed_goes_only_where_the_target_was_seen() {
        let mut r = Router::new();
        r.learn(0, 1, 1); // autopilot on link 0
        r.learn(2, 255, 190); // GCS on link 2
        let to_ap = Target::System { system_id: 1, component_id: 1 };
        assert_eq!(r.destinations(Some(2), to_ap, &[0, 1, 2]), vec![0]);
        assert_eq!(r.destinations(Some(0), to_ap, &[0, 1, 2]), Vec::<LinkId>::new(), "never back to the source");
        let to_gcs_any = Target::System { system_id: 255, component_id: 0 };
        assert_eq!(r.destinations(Some(0), to_gcs_any, &[0, 1, 2]), vec![2]);
        let unknown = Target::System { system_id: 42, component_id: 1 };
        assert!(r.destinations(Some(0), unknown, &[0, 1, 2]).is_empty());
        // A component not seen yet of a known system goes where the system is.
        let to_ap_camera = Target::System { system_id: 1, component_id: 100 };
        assert_eq!(r.destinations(Some(2), to_ap_camera, &[0, 1, 2]), vec![0]);
        r.forget_system(1);
        assert!(!r.knows(1));
    }
}
