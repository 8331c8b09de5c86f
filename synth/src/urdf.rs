//! Reading serial arms from URDF (through the `urdf-rs` crate).
//!
//! Supported: a tree whose moving joints (`revolute`, `continuous`) form one chain from
//! the root; `fixed` joints anywhere (their child links are lumped into the moving link
//! they hang from). Rejected with the offending element named: `prismatic`, `floating`,
//! `planar` or `spherical` joints, a moving link without `<inertial>` (urdf-rs reads a
//! missing one as zero mass), a link that is the child of two joints or lies on a loop,
//! a branch in the moving chain, a non-finite number.
//!
//! Viscous friction per joint is taken from `<dynamics damping=…>` (0 when absent); a
//! scenario may override it. URDF carries no motor data.

use crate::arm::Params;
use crate::chain::{RevoluteJoint, SerialChain, chain_params};
use crate::error::SynthError;
use crate::spatial::{Inertial, Pose, inertial_from_com, inertial_in_parent, rpy};
use nalgebra::Vector3;
use std::collections::{HashMap, HashSet};

/// A serial arm read from URDF: the chain and its parameters.
#[derive(Debug, Clone)]
pub struct UrdfArm<const N: usize, const P: usize> {
    /// The kinematic chain.
    pub chain: SerialChain<N, P>,
    /// `a = [π_1 … π_N, d_1 … d_N]` as the file describes the arm.
    pub params: Params<P>,
    /// The robot's name.
    pub name: String,
}

fn err(element: impl Into<String>, value: impl ToString, reason: impl Into<String>) -> SynthError {
    SynthError::new(element, value, reason)
}

fn pose(p: &urdf_rs::Pose) -> Pose {
    Pose {
        r: rpy(p.rpy[0], p.rpy[1], p.rpy[2]),
        p: Vector3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
    }
}

fn finite_pose(what: &str, p: &urdf_rs::Pose) -> Result<(), SynthError> {
    if p.xyz.iter().chain(p.rpy.iter()).all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(err(
            what,
            format!(
                "xyz {} rpy {}",
                crate::dh::plain(&p.xyz.0),
                crate::dh::plain(&p.rpy.0)
            ),
            "must be finite numbers",
        ))
    }
}

/// The link's inertial parameters about its own frame, or `None` if it has no mass.
fn link_inertial(link: &urdf_rs::Link) -> Result<Option<Inertial>, SynthError> {
    let i = &link.inertial;
    let t = &i.inertia;
    let vals = [i.mass.value, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if !vals.iter().all(|x| x.is_finite()) {
        return Err(err(
            format!("link {} <inertial>", link.name),
            crate::dh::plain(&vals),
            "must be finite numbers",
        ));
    }
    finite_pose(&format!("link {} <inertial><origin>", link.name), &i.origin)?;
    if i.mass.value < 0.0 {
        return Err(err(
            format!("link {} <mass>", link.name),
            i.mass.value,
            "must be >= 0",
        ));
    }
    if i.mass.value == 0.0 && vals[1..].iter().all(|x| *x == 0.0) {
        return Ok(None);
    }
    // The same physical checks as a DH table's.
    let ic = crate::dh::check_inertia(
        &format!("link {} <inertia>", link.name),
        &[t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz],
    )?;
    let o = pose(&i.origin);
    // Inertia about the centre of mass, given in the inertial frame; rotate to the link frame.
    let ic_link = o.r * ic * o.r.transpose();
    Ok(Some(inertial_from_com(i.mass.value, &o.p, &ic_link)))
}

/// Each link's inertia about its centre of mass as the file gives it,
/// `(name, [ixx, ixy, ixz, iyy, iyz, izz])`, for the links that have one, in file order.
pub fn link_inertias(text: &str) -> Result<Vec<(String, [f64; 6])>, SynthError> {
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| err("URDF", "<file>", format!("cannot parse: {e}")))?;
    Ok(robot
        .links
        .iter()
        .map(|l| {
            let t = &l.inertial.inertia;
            (l, [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz])
        })
        // No <inertial> (or an all-zero one): a massless frame, as the loader treats it.
        .filter(|(l, t)| l.inertial.mass.value != 0.0 || t.iter().any(|x| *x != 0.0))
        .map(|(l, t)| (l.name.clone(), t))
        .collect())
}

/// Number of moving joints of a URDF serial arm (to choose the arm's size before loading).
pub fn count_moving_joints(text: &str) -> Result<usize, SynthError> {
    Ok(walk(text)?.joints.len())
}

struct Walked {
    name: String,
    joints: Vec<RevoluteJoint>,
    inertials: Vec<Inertial>,
    damping: Vec<f64>,
}

fn walk(text: &str) -> Result<Walked, SynthError> {
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| err("URDF", "<file>", format!("cannot parse: {e}")))?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut parent_of: HashMap<&str, &str> = HashMap::new();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        use urdf_rs::JointType::*;
        match j.joint_type {
            Revolute | Continuous | Fixed => {}
            Prismatic | Floating | Planar | Spherical => {
                return Err(err(
                    format!("joint {}", j.name),
                    format!("type {:?}", j.joint_type).to_lowercase(),
                    "is not supported: rled handles revolute, continuous and fixed joints",
                ));
            }
        }
        if j.parent.link == j.child.link {
            return Err(err(
                format!("joint {}", j.name),
                format!("parent {} child {}", j.parent.link, j.child.link),
                "a joint cannot connect a link to itself",
            ));
        }
        for l in [&j.parent.link, &j.child.link] {
            if !links.contains_key(l.as_str()) {
                return Err(err(
                    format!("joint {}", j.name),
                    l,
                    "names a link that does not exist",
                ));
            }
        }
        if let Some(prev) = parent_of.insert(j.child.link.as_str(), j.name.as_str()) {
            return Err(err(
                format!("link {}", j.child.link),
                format!("child of joints {prev} and {}", j.name),
                "a link may have one parent joint: the model has a loop",
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_of.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(err(
                "URDF",
                "<no root link>",
                "every link is a child: the model has a loop",
            ));
        }
        many => {
            return Err(err(
                "URDF",
                format!("roots {}", many.join(", ")),
                "the links form more than one tree",
            ));
        }
    };

    let mut out = Walked {
        name: robot.name.clone(),
        joints: vec![],
        inertials: vec![],
        damping: vec![],
    };
    // Walk from the root: `current` is the last moving link (None: the fixed base), `offset`
    // the pose of the link being visited in `current`'s frame.
    let mut visited: HashSet<&str> = HashSet::new();
    // Stack entries: (link, its pose in `current`'s frame, current, whether the link is
    // attached by a fixed joint and so lumped into `current`).
    let mut stack: Vec<(&str, Pose, Option<usize>, bool)> =
        vec![(root, Pose::identity(), None, false)];
    while let Some((link, offset, current, lumped)) = stack.pop() {
        if !visited.insert(link) {
            return Err(err(
                format!("link {link}"),
                "visited twice",
                "the model has a loop",
            ));
        }
        if let (Some(k), true) = (current, lumped) {
            if let Some(pi) = link_inertial(links[link])? {
                out.inertials[k] += inertial_in_parent(&pi, &offset);
            }
        }
        let kids = children.get(link).map(|v| v.as_slice()).unwrap_or(&[]);
        let moving: Vec<&&urdf_rs::Joint> = kids
            .iter()
            .filter(|j| j.joint_type != urdf_rs::JointType::Fixed)
            .collect();
        if moving.len() > 1 {
            return Err(err(
                format!("link {link}"),
                format!(
                    "moving joints {}",
                    moving
                        .iter()
                        .map(|j| j.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                "branches: rled handles serial chains",
            ));
        }
        for j in kids {
            finite_pose(&format!("joint {} <origin>", j.name), &j.origin)?;
            let o = offset.then(&pose(&j.origin));
            if j.joint_type == urdf_rs::JointType::Fixed {
                stack.push((j.child.link.as_str(), o, current, true));
                continue;
            }
            if out.joints.len() != current.map_or(0, |k| k + 1) {
                return Err(err(
                    format!("joint {}", j.name),
                    "second moving branch",
                    "branches: rled handles serial chains",
                ));
            }
            let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            if !(axis.iter().all(|x| x.is_finite()) && axis.norm() > 0.0) {
                return Err(err(
                    format!("joint {} <axis>", j.name),
                    crate::dh::plain(&j.axis.xyz.0),
                    "must be a non-zero finite vector",
                ));
            }
            let limits = if j.joint_type == urdf_rs::JointType::Revolute {
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                if !(lo.is_finite() && hi.is_finite()) {
                    return Err(err(
                        format!("joint {} <limit>", j.name),
                        format!("lower {lo} upper {hi}"),
                        "must be finite numbers",
                    ));
                }
                if lo > hi {
                    return Err(err(
                        format!("joint {} <limit>", j.name),
                        format!("lower {lo} upper {hi}"),
                        "must have lower <= upper",
                    ));
                }
                if lo.is_finite() && hi.is_finite() && lo < hi {
                    Some((lo, hi))
                } else {
                    None
                }
            } else {
                None
            };
            let damping = j.dynamics.as_ref().map_or(0.0, |d| d.damping);
            if !(damping.is_finite() && damping >= 0.0) {
                return Err(err(
                    format!("joint {} <dynamics damping>", j.name),
                    damping,
                    "must be a finite number >= 0",
                ));
            }
            let child = links[j.child.link.as_str()];
            let Some(pi) = link_inertial(child)? else {
                return Err(err(
                    format!("link {}", child.name),
                    "no <inertial> (or zero mass)",
                    "a link moved by a joint needs its mass and inertia",
                ));
            };
            out.joints.push(RevoluteJoint {
                name: j.name.clone(),
                origin: o,
                axis: axis.normalize(),
                limits,
            });
            out.inertials.push(pi);
            out.damping.push(damping);
            stack.push((
                j.child.link.as_str(),
                Pose::identity(),
                Some(out.joints.len() - 1),
                false,
            ));
        }
    }
    if let Some(l) = robot
        .links
        .iter()
        .find(|l| !visited.contains(l.name.as_str()))
    {
        return Err(err(
            format!("link {}", l.name),
            "not reached from the root",
            "it lies on a loop of joints: the model must be a tree",
        ));
    }
    if out.joints.is_empty() {
        return Err(err(
            "URDF",
            "<no moving joints>",
            "the arm needs at least one revolute or continuous joint",
        ));
    }
    Ok(out)
}

/// Load an arm with exactly `N` moving joints (`P = 11 N`), with gravity `gravity` (m/s²)
/// in the root link's frame.
pub fn load<const N: usize, const P: usize>(
    text: &str,
    gravity: Vector3<f64>,
) -> Result<UrdfArm<N, P>, SynthError> {
    let w = walk(text)?;
    if w.joints.len() != N {
        return Err(err(
            "URDF",
            format!("{} moving joints", w.joints.len()),
            format!("expected {N}"),
        ));
    }
    let inertials: [Inertial; N] = std::array::from_fn(|i| w.inertials[i]);
    let damping: [f64; N] = std::array::from_fn(|i| w.damping[i]);
    let params = chain_params::<N, P>(&inertials, &damping);
    Ok(UrdfArm {
        chain: SerialChain::new(w.joints, gravity)?,
        params,
        name: w.name,
    })
}
