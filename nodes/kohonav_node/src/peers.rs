//! No silent stall: a node says when a topic it needs has no matched peer (the simulator: no
//! writer of moves; the controller: no writer of sensor readings), within [`WARN_AFTER`],
//! again every [`REPEAT`] while it lasts, and once more when a peer matches.
//!
//! Why: a robot whose peers never discover each other (too many participants for the
//! localhost peer range, a wrong domain, a static peer that is not there) stood at step 0
//! with its simulator re-sending step 0, and printed nothing.
//!
//! [`PeerWatch::update`] is pure: it takes the peer counts and the time and returns what to
//! say; [`PeerWatch::check`] counts on a node's graph at most every [`CHECK_EVERY`] and logs.

use std::time::{Duration, Instant};

/// How long a needed topic may have no peer before the first warning (the issue asks for
/// "within 5 s"; discovery on one host takes well under a second when it works).
pub const WARN_AFTER: Duration = Duration::from_secs(3);

/// How often the warning repeats while the topic still has no peer.
pub const REPEAT: Duration = Duration::from_secs(30);

/// How often [`PeerWatch::check`] counts: each count copies the participant's list of
/// discovered endpoints, which grows with the fleet.
pub const CHECK_EVERY: Duration = Duration::from_secs(1);

/// Which side of a topic the node needs on the other end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// The node reads the topic: it needs a writer.
    Publisher,
    /// The node writes the topic: it needs a reader.
    Subscriber,
}

impl Peer {
    fn name(self) -> &'static str {
        match self {
            Peer::Publisher => "publisher",
            Peer::Subscriber => "subscriber",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// No peer since `since`; `warnings` warnings so far, the last at `last`.
    Alone {
        since: Instant,
        warnings: u32,
        last: Option<Instant>,
    },
    Matched,
}

/// Topics that are needed together (the three sensors and the outcome): one line for them.
#[derive(Debug)]
struct Need {
    topics: Vec<String>,
    peer: Peer,
    /// What the node waits for there, in words ("a controller's moves").
    why: String,
    state: State,
}

/// What happened to a needed topic since the last poll.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Still no peer on `missing` (indices into the need's topics) after `for_s` seconds (the
    /// `n`-th warning).
    Alone {
        need: usize,
        missing: Vec<usize>,
        for_s: f64,
        n: u32,
    },
    /// A peer matched after `after_s` seconds without one; `warned`: whether it had been
    /// warned about (only then is it news worth a line at info level).
    Matched {
        need: usize,
        after_s: f64,
        warned: bool,
    },
    /// The last peer of `gone` (indices into its topics) went away (a stopped or killed
    /// peer, or one whose lease ended).
    Lost { need: usize, gone: Vec<usize> },
}

/// The topics a node cannot do without, and whether each has a peer.
#[derive(Debug)]
pub struct PeerWatch {
    node: String,
    /// Where the node looks for peers: `domain 3, discovery LOCALHOST (...)`.
    reach: String,
    needs: Vec<Need>,
    last_check: Option<Instant>,
}

impl PeerWatch {
    /// For node `node` (its fully qualified name) looking for peers as `reach` says.
    pub fn new(node: impl Into<String>, reach: impl Into<String>) -> PeerWatch {
        PeerWatch {
            node: node.into(),
            reach: reach.into(),
            needs: Vec::new(),
            last_check: None,
        }
    }

    /// Watches `topics` (resolved names) for a `peer` on each, counting from `now`: met when
    /// every one has a peer. The index that [`PeerWatch::update`]'s counts are asked for.
    pub fn need(&mut self, topics: Vec<String>, peer: Peer, why: &str, now: Instant) -> usize {
        self.needs.push(Need {
            topics,
            peer,
            why: why.to_string(),
            state: State::Alone {
                since: now,
                warnings: 0,
                last: None,
            },
        });
        self.needs.len() - 1
    }

    /// Takes in the peer count of each need's topics (`count(i, j)`: need `i`, topic `j`) at
    /// `now`: what to say.
    pub fn update(&mut self, now: Instant, count: impl Fn(usize, usize) -> usize) -> Vec<Event> {
        let mut events = Vec::new();
        for (i, need) in self.needs.iter_mut().enumerate() {
            let missing: Vec<usize> = (0..need.topics.len())
                .filter(|&j| count(i, j) == 0)
                .collect();
            let matched = missing.is_empty();
            match (need.state, matched) {
                (State::Matched, true) => {}
                (State::Matched, false) => {
                    need.state = State::Alone {
                        since: now,
                        warnings: 0,
                        last: None,
                    };
                    events.push(Event::Lost {
                        need: i,
                        gone: missing,
                    });
                }
                (
                    State::Alone {
                        since, warnings, ..
                    },
                    true,
                ) => {
                    need.state = State::Matched;
                    events.push(Event::Matched {
                        need: i,
                        after_s: (now - since).as_secs_f64(),
                        warned: warnings > 0,
                    });
                }
                (
                    State::Alone {
                        since,
                        warnings,
                        last,
                    },
                    false,
                ) => {
                    let due = match last {
                        None => now - since >= WARN_AFTER,
                        Some(t) => now - t >= REPEAT,
                    };
                    if due {
                        need.state = State::Alone {
                            since,
                            warnings: warnings + 1,
                            last: Some(now),
                        };
                        events.push(Event::Alone {
                            need: i,
                            missing,
                            for_s: (now - since).as_secs_f64(),
                            n: warnings + 1,
                        });
                    }
                }
            }
        }
        events
    }

    /// The log line of `event`, and whether it is a warning.
    pub fn line(&self, event: &Event) -> (bool, String) {
        let (node, reach) = (&self.node, &self.reach);
        let names = |need: &Need, which: &[usize]| -> String {
            let names: Vec<&str> = which.iter().map(|&j| need.topics[j].as_str()).collect();
            names.join(", ")
        };
        match event {
            Event::Alone {
                need,
                missing,
                for_s,
                n,
            } => {
                let need = &self.needs[*need];
                let again = if *n > 1 { " still" } else { "" };
                (
                    true,
                    format!(
                        "{node}:{again} no {} on {} after {for_s:.0} s ({reach}): waiting for {}; is it running, on this domain, and can discovery reach it?",
                        need.peer.name(),
                        names(need, missing),
                        need.why
                    ),
                )
            }
            Event::Matched {
                need,
                after_s,
                warned,
            } => {
                let need = &self.needs[*need];
                let all: Vec<usize> = (0..need.topics.len()).collect();
                (
                    false,
                    format!(
                        "{node}: found a {} on {}{}",
                        need.peer.name(),
                        names(need, &all),
                        if *warned {
                            format!(" after {after_s:.1} s")
                        } else {
                            String::new()
                        }
                    ),
                )
            }
            Event::Lost { need, gone } => {
                let need = &self.needs[*need];
                (
                    false,
                    format!(
                        "{node}: the last {} on {} is gone",
                        need.peer.name(),
                        names(need, gone)
                    ),
                )
            }
        }
    }

    /// Counts each needed topic's peers on `node`'s graph (endpoints discovered on the topic,
    /// as `ros2 topic info` counts them; a peer whose QoS cannot match is the QoS watch's
    /// warning) and logs what [`PeerWatch::update`] says; does nothing if the last count was
    /// less than [`CHECK_EVERY`] ago. Call it from the node's housekeeping tick, with its
    /// ros2-client node (`RosNode::node`).
    pub fn check(&mut self, node: &ros2_client::Node) {
        let now = Instant::now();
        if self.last_check.is_some_and(|t| now - t < CHECK_EVERY) {
            return;
        }
        self.last_check = Some(now);
        let counts: Vec<Vec<usize>> = self
            .needs
            .iter()
            .map(|n| {
                n.topics
                    .iter()
                    .map(|t| match n.peer {
                        Peer::Publisher => node.publisher_count(t),
                        Peer::Subscriber => node.subscription_count(t),
                    })
                    .collect()
            })
            .collect();
        self.log(now, |i, j| counts[i][j]);
    }

    /// [`PeerWatch::update`], logging each event: warnings at warn, the rest at info except
    /// a first match nobody was warned about (debug: every run has one per topic).
    pub fn log(&mut self, now: Instant, count: impl Fn(usize, usize) -> usize) {
        for event in self.update(now, count) {
            let (warn, line) = self.line(&event);
            match event {
                _ if warn => log::warn!("{line}"),
                Event::Matched { warned: false, .. } => log::debug!("{line}"),
                _ => log::info!("{line}"),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(start: Instant, s: f64) -> Instant {
        start + Duration::from_secs_f64(s)
    }

    fn topics(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_topic_without_a_peer_is_warned_about_within_five_seconds_then_every_thirty() {
        let t0 = Instant::now();
        let mut w = PeerWatch::new("/r3/simulator", "domain 0, discovery LOCALHOST");
        let moves = w.need(
            topics(&["/r3/robot/cmd_move"]),
            Peer::Publisher,
            "moves",
            t0,
        );
        let mut warned_at = Vec::new();
        // Polled every 50 ms for 95 s, never a peer.
        for k in 0..=1900 {
            let now = at(t0, f64::from(k) * 0.05);
            for e in w.update(now, |_, _| 0) {
                let Event::Alone {
                    need,
                    missing,
                    for_s,
                    n,
                } = e
                else {
                    panic!("{e:?}")
                };
                assert_eq!((need, missing), (moves, vec![0]));
                assert_eq!(n as usize, warned_at.len() + 1);
                warned_at.push(for_s);
            }
        }
        assert_eq!(warned_at.len(), 4, "{warned_at:?}");
        assert!((warned_at[0] - 3.0).abs() < 0.06, "{warned_at:?}");
        for pair in warned_at.windows(2) {
            assert!((pair[1] - pair[0] - 30.0).abs() < 0.06, "{warned_at:?}");
        }
    }

    #[test]
    fn one_line_names_node_the_topics_missing_domain_and_range() {
        let t0 = Instant::now();
        let mut w = PeerWatch::new(
            "/r3/controller",
            "domain 7, discovery LOCALHOST (127.0.0.1), no static peers",
        );
        let sensors = topics(&["/r3/s/left", "/r3/s/ahead", "/r3/s/right"]);
        w.need(sensors, Peer::Publisher, "sensor readings", t0);
        // Only "ahead" has a writer: the other two are named.
        let events = w.update(at(t0, 3.0), |_, j| usize::from(j == 1));
        assert_eq!(events.len(), 1);
        let (warn, line) = w.line(&events[0]);
        assert!(warn);
        for part in [
            "/r3/controller:",
            "no publisher on /r3/s/left, /r3/s/right after 3 s",
            "sensor readings",
            "domain 7",
            "LOCALHOST",
        ] {
            assert!(line.contains(part), "{part:?} not in {line:?}");
        }
        let again = w.update(at(t0, 33.0), |_, _| 0);
        let line = w.line(&again[0]).1;
        assert!(line.contains("still no publisher on /r3/s/left, /r3/s/ahead, /r3/s/right"));
    }

    #[test]
    fn a_match_after_a_warning_is_news_and_a_lost_peer_starts_the_clock_again() {
        let t0 = Instant::now();
        let mut w = PeerWatch::new("/simulator", "domain 0");
        w.need(topics(&["/robot/cmd_move"]), Peer::Publisher, "moves", t0);
        w.need(
            topics(&["/robot/outcome"]),
            Peer::Subscriber,
            "a reader",
            t0,
        );
        // The second matches at once: a quiet (debug) match, never a warning.
        assert_eq!(
            w.update(at(t0, 0.1), |i, _| i),
            vec![Event::Matched {
                need: 1,
                after_s: 0.1,
                warned: false
            }]
        );
        assert!(matches!(
            w.update(at(t0, 3.1), |i, _| i)[..],
            [Event::Alone { need: 0, n: 1, .. }]
        ));
        let m = w.update(at(t0, 4.0), |_, _| 1);
        assert_eq!(
            m,
            vec![Event::Matched {
                need: 0,
                after_s: 4.0,
                warned: true
            }]
        );
        let (warn, line) = w.line(&m[0]);
        assert!(!warn);
        assert_eq!(
            line,
            "/simulator: found a publisher on /robot/cmd_move after 4.0 s"
        );
        // Matched: silent however long.
        assert!(w.update(at(t0, 100.0), |_, _| 1).is_empty());
        // The peer goes: said once, then a fresh 3 s before the next warning.
        assert_eq!(
            w.update(at(t0, 101.0), |i, _| i),
            vec![Event::Lost {
                need: 0,
                gone: vec![0]
            }]
        );
        assert!(w.update(at(t0, 103.9), |i, _| i).is_empty());
        assert!(matches!(
            w.update(at(t0, 104.0), |i, _| i)[..],
            [Event::Alone { need: 0, n: 1, .. }]
        ));
    }
}
