//! Stage 1: the candidate channels and load cases of a test design, validated against the model.
//!
//! A channel is one reading direction, read in every load case of the test: a gauge (a node
//! translation) or an inclinometer (a rotation, at a node or a joint's branch end). Defaults
//! ([`Candidates::defaults`]): every unsupported node translation in x, y, z, every free joint
//! branch rotation, and the model's load cases.

use super::DesignError;
use crate::frame::model::{Dof, DofLabel};
use crate::frame::{FrameError, Structure};
use serde::{Deserialize, Serialize};

/// At most this many candidate channels (fixed ones included); more is
/// [`DesignError::TooManyCandidates`] before anything is allocated. Above
/// [`super::information::FULL_FIELD_ABOVE`] the rows come from the whole structure's sparse
/// system; what grows with the count is the rows themselves (channels x parameters per case,
/// 86 MB for 45 parameters and 12 cases at this count) and the layout search.
pub const MAX_CANDIDATE_CHANNELS: usize = 20000;

/// What a channel is, and which budget it counts against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum ChannelKind {
    /// A translation (displacement gauge): counts against the gauge budget.
    Gauge,
    /// A rotation (inclinometer): counts against the inclinometer budget.
    Inclinometer,
}

impl ChannelKind {
    /// A rotation is read by an inclinometer, a translation by a gauge.
    pub fn of(l: &DofLabel) -> ChannelKind {
        if l.dof.is_rotation() {
            ChannelKind::Inclinometer
        } else {
            ChannelKind::Gauge
        }
    }
}

/// The candidates file (`--candidates C.json`): every field optional, a missing one takes its
/// default. `fixed` are channels the rig already has: in every layout, outside the budget.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Candidates {
    /// The selectable channels; None: [`Candidates::default_channels`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channels: Option<Vec<DofLabel>>,
    /// The candidate load cases by name; None: every load case of the model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cases: Option<Vec<String>>,
    /// Channels the rig already has: in every layout, outside the budget (empty by default).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fixed: Vec<DofLabel>,
}

/// Candidates checked against the model: labels, their global DOFs and the case indices.
#[derive(Debug, Clone)]
pub struct Validated {
    /// Selectable channels, then the fixed ones (`n_fixed` of them, at the end).
    pub channels: Vec<DofLabel>,
    /// Per channel, its global DOF.
    pub dofs: Vec<usize>,
    /// Number of fixed channels, at the end of `channels`.
    pub n_fixed: usize,
    /// Model load-case indices.
    pub cases: Vec<usize>,
}

impl Validated {
    /// The channels the design may choose (the fixed ones are always in).
    pub fn n_selectable(&self) -> usize {
        self.channels.len() - self.n_fixed
    }

    /// The kind of channel `i`.
    pub fn kind(&self, i: usize) -> ChannelKind {
        ChannelKind::of(&self.channels[i])
    }
}

impl Candidates {
    /// Every unsupported node translation (x, y, z; at a joint node the joint's translation),
    /// every free branch-end rotation of every joint. Tied DOFs appear once.
    pub fn default_channels(s: &Structure) -> Vec<DofLabel> {
        let mut out = vec![];
        let mut seen = std::collections::HashSet::new();
        let mut push = |l: DofLabel, out: &mut Vec<DofLabel>| {
            if let Ok(g) = s.dof_of("candidate", &l) {
                if !s.fixed[g] && seen.insert(g) {
                    out.push(l);
                }
            }
        };
        for n in &s.model.nodes {
            for dof in [Dof::Ux, Dof::Uy, Dof::Uz] {
                push(
                    DofLabel {
                        node: n.id,
                        branch: None,
                        dof,
                    },
                    &mut out,
                );
            }
        }
        for j in &s.joints {
            for &b in &j.branches {
                for dof in [Dof::Rx, Dof::Ry, Dof::Rz] {
                    push(
                        DofLabel {
                            node: j.node,
                            branch: Some(b),
                            dof,
                        },
                        &mut out,
                    );
                }
            }
        }
        out
    }

    /// The defaults of [`Candidates::defaults`] with the model's load cases.
    pub fn defaults(s: &Structure) -> Candidates {
        Candidates {
            channels: Some(Self::default_channels(s)),
            cases: Some(s.case_names.clone()),
            fixed: vec![],
        }
    }

    /// Check every channel (a known node, a free DOF, each DOF once) and every case.
    ///
    /// # Errors
    ///
    /// - [`DesignError::TooManyCandidates`] when the channels and fixed channels together exceed
    ///   [`MAX_CANDIDATE_CHANNELS`].
    /// - [`DesignError::UnknownNode`], [`DesignError::InvalidChannel`] or
    ///   [`DesignError::SupportedDof`] for a channel that is not a free DOF of `s`, and
    ///   [`DesignError::DuplicateChannel`] for a DOF given twice.
    /// - [`DesignError::NoCandidates`] when there is no candidate channel (only fixed ones) or no
    ///   load case.
    /// - [`DesignError::UnknownCase`] or [`DesignError::DuplicateCase`] for a load case not in
    ///   `s` or given twice.
    pub fn validate(&self, s: &Structure) -> Result<Validated, DesignError> {
        let channels = self.channels.clone().unwrap_or_else(|| Self::default_channels(s));
        let n_fixed = self.fixed.len();
        let all: Vec<DofLabel> = channels.iter().chain(&self.fixed).copied().collect();
        if all.len() > MAX_CANDIDATE_CHANNELS {
            return Err(DesignError::TooManyCandidates {
                count: all.len(),
                max: MAX_CANDIDATE_CHANNELS,
            });
        }
        let mut dofs = Vec::with_capacity(all.len());
        let mut first = std::collections::HashMap::new();
        for (index, l) in all.iter().enumerate() {
            let g = channel_dof(s, index, l)?;
            if let Some(&f) = first.get(&g) {
                return Err(DesignError::DuplicateChannel {
                    index,
                    label: l.to_string(),
                    first: f,
                });
            }
            first.insert(g, index);
            dofs.push(g);
        }
        if all.len() == n_fixed {
            return Err(DesignError::NoCandidates { what: "channels" });
        }
        let cases = self.case_indices(s)?;
        Ok(Validated {
            channels: all,
            dofs,
            n_fixed,
            cases,
        })
    }

    fn case_indices(&self, s: &Structure) -> Result<Vec<usize>, DesignError> {
        let names = self.cases.clone().unwrap_or_else(|| s.case_names.clone());
        let mut out = vec![];
        for (index, case) in names.iter().enumerate() {
            let c = s
                .case_names
                .iter()
                .position(|n| n == case)
                .ok_or_else(|| DesignError::UnknownCase {
                    index,
                    case: case.clone(),
                })?;
            if out.contains(&c) {
                return Err(DesignError::DuplicateCase {
                    index,
                    case: case.clone(),
                });
            }
            out.push(c);
        }
        if out.is_empty() {
            return Err(DesignError::NoCandidates { what: "load cases" });
        }
        Ok(out)
    }
}

/// The global DOF of candidate `index`, or the named reason it cannot be a channel.
fn channel_dof(s: &Structure, index: usize, l: &DofLabel) -> Result<usize, DesignError> {
    if !s.model.nodes.iter().any(|n| n.id == l.node) {
        return Err(DesignError::UnknownNode { index, node: l.node });
    }
    let g = s
        .dof_of("candidate channel", l)
        .map_err(|e| DesignError::InvalidChannel {
            index,
            label: l.to_string(),
            reason: match e {
                FrameError::BranchRequired { .. } => "a rotation at a joint node needs its branch".into(),
                other => other.to_string(),
            },
        })?;
    if s.fixed[g] {
        return Err(DesignError::SupportedDof {
            index,
            label: l.to_string(),
        });
    }
    Ok(g)
}
