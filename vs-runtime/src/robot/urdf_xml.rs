//! The URDF elements the model uses, read from XML (`roxmltree`) with located errors.
//!
//! Only what a rigid-body model needs is read: `<robot name>`, each `<link name>` with
//! its `<inertial>` (`<origin>`, `<mass>`, `<inertia>`), and each `<joint name type>`
//! with its `<origin>`, `<parent>`, `<child>`, `<axis>`, `<limit>` and `<mimic>`.
//! Everything else (`<visual>`, `<collision>`, `<transmission>`, `<gazebo>`, materials,
//! unknown elements) is skipped, as ROS's `urdfdom` does. Defaults follow the URDF
//! specification: an absent `<origin>` is the identity, an absent `<inertial>` is a
//! massless link, an absent `<axis>` is `1 0 0`, absent `<inertia>` or `<limit>`
//! attributes are 0. Errors say what is wrong and at which line and column.
//!
//! Why not the `urdf-rs` crate (used until issue 10): it parses through serde with three
//! XML libraries and `regex`, about two minutes of compilation on a 2-core machine for
//! ~200 lines of schema mapping; `roxmltree` is a small, dependency-free, well-kept XML
//! parser that also gives the text positions the error messages need.

use roxmltree::{Document, Node};

/// A URDF `<origin>`: translation `xyz` (m) and roll-pitch-yaw `rpy` (rad, fixed axes
/// X, Y, Z), the child frame in the parent frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Origin {
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
}

/// A URDF `<inertia>` (kg·m², about the centre of mass, in the `<inertial>` frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Inertia {
    pub ixx: f64,
    pub ixy: f64,
    pub ixz: f64,
    pub iyy: f64,
    pub iyz: f64,
    pub izz: f64,
}

/// A URDF `<inertial>`: the centre-of-mass frame, the mass (kg) and the inertia.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Inertial {
    pub origin: Origin,
    pub mass: f64,
    pub inertia: Inertia,
}

/// A URDF `<link>`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Link {
    pub name: String,
    pub inertial: Inertial,
}

/// The `type` of a URDF `<joint>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum JointType {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
    Floating,
    Planar,
    Spherical,
}

impl JointType {
    /// The URDF spelling.
    pub fn name(self) -> &'static str {
        match self {
            JointType::Revolute => "revolute",
            JointType::Continuous => "continuous",
            JointType::Prismatic => "prismatic",
            JointType::Fixed => "fixed",
            JointType::Floating => "floating",
            JointType::Planar => "planar",
            JointType::Spherical => "spherical",
        }
    }

    const ALL: [JointType; 7] = [
        JointType::Revolute,
        JointType::Continuous,
        JointType::Prismatic,
        JointType::Fixed,
        JointType::Floating,
        JointType::Planar,
        JointType::Spherical,
    ];
}

/// A URDF `<limit>`: position bounds (rad or m); both 0 when the element is absent. An
/// absent bound is 0 before URDF 1.2 and ±∞ from 1.2 on (`<robot version="1.2">`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Limit {
    pub lower: f64,
    pub upper: f64,
}

/// A URDF `<joint>`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Joint {
    pub name: String,
    pub joint_type: JointType,
    pub origin: Origin,
    pub parent: String,
    pub child: String,
    pub axis: [f64; 3],
    pub limit: Limit,
    /// The joint this one mimics, if any.
    pub mimic: Option<String>,
}

/// A URDF `<robot>`: its links and joints in file order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Urdf {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
}

/// Parses a URDF document. The error is a message that starts with `line L, column C:`.
pub(crate) fn parse(xml: &str) -> Result<Urdf, String> {
    let doc = Document::parse(xml).map_err(|e| {
        let p = e.pos();
        format!("line {}, column {}: {e}", p.row, p.col)
    })?;
    let root = doc.root_element();
    let version = root.attribute("version").unwrap_or("1.0");
    let v12 = version
        .split_once('.')
        .and_then(|(a, b)| Some((a.trim().parse::<u32>().ok()?, b.trim().parse::<u32>().ok()?)))
        .is_some_and(|v| v >= (1, 2));
    let r = Reader {
        doc: &doc,
        unbounded_default: v12,
    };
    if root.tag_name().name() != "robot" {
        return Err(format!(
            "{}: the root element is <{}>; a URDF's root element is <robot>",
            r.at(root),
            root.tag_name().name()
        ));
    }
    let mut links = Vec::new();
    let mut joints = Vec::new();
    for n in root.children().filter(Node::is_element) {
        match n.tag_name().name() {
            "link" => links.push(r.link(n)?),
            "joint" => joints.push(r.joint(n)?),
            _ => {}
        }
    }
    Ok(Urdf {
        name: root.attribute("name").unwrap_or_default().to_string(),
        links,
        joints,
    })
}

struct Reader<'d, 'i> {
    doc: &'d Document<'i>,
    /// URDF ≥ 1.2: an absent `<limit>` bound is unbounded (±∞), not 0.
    unbounded_default: bool,
}

impl Reader<'_, '_> {
    fn at(&self, n: Node<'_, '_>) -> String {
        let p = self.doc.text_pos_at(n.range().start);
        format!("line {}, column {}", p.row, p.col)
    }

    fn required<'a>(&self, n: Node<'a, '_>, attr: &str) -> Result<&'a str, String> {
        n.attribute(attr).ok_or_else(|| {
            format!(
                "{}: <{}> has no '{attr}' attribute; add {attr}=\"...\"",
                self.at(n),
                n.tag_name().name()
            )
        })
    }

    fn child<'a, 'i>(&self, n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
        n.children()
            .find(|c| c.is_element() && c.tag_name().name() == tag)
    }

    fn required_child<'a, 'i>(&self, n: Node<'a, 'i>, tag: &str) -> Result<Node<'a, 'i>, String> {
        self.child(n, tag).ok_or_else(|| {
            format!(
                "{}: <{}{}> has no <{tag}> element; add one",
                self.at(n),
                n.tag_name().name(),
                n.attribute("name")
                    .map(|s| format!(" name=\"{s}\""))
                    .unwrap_or_default()
            )
        })
    }

    /// The numbers of attribute `attr` (whitespace-separated), `default` when absent.
    fn numbers<const K: usize>(
        &self,
        n: Node<'_, '_>,
        attr: &str,
        default: [f64; K],
    ) -> Result<[f64; K], String> {
        let Some(text) = n.attribute(attr) else {
            return Ok(default);
        };
        let bad = |why: &str| {
            format!(
                "{}: <{} {attr}=\"{text}\">: {why}",
                self.at(n),
                n.tag_name().name()
            )
        };
        let mut out = [0.0; K];
        let mut words = text.split_whitespace();
        for (k, o) in out.iter_mut().enumerate() {
            let w = words.next().ok_or_else(|| {
                bad(&format!(
                    "{} number(s) where {K} are needed; write {K} numbers separated by spaces",
                    k
                ))
            })?;
            *o = w
                .parse::<f64>()
                .map_err(|_| bad(&format!("'{w}' is not a number")))?;
        }
        if words.next().is_some() {
            return Err(bad(&format!(
                "more than {K} numbers; write {K} numbers separated by spaces"
            )));
        }
        Ok(out)
    }

    fn number(&self, n: Node<'_, '_>, attr: &str) -> Result<f64, String> {
        Ok(self.numbers::<1>(n, attr, [0.0])?[0])
    }

    fn origin(&self, parent: Node<'_, '_>) -> Result<Origin, String> {
        match self.child(parent, "origin") {
            None => Ok(Origin::default()),
            Some(o) => Ok(Origin {
                xyz: self.numbers(o, "xyz", [0.0; 3])?,
                rpy: self.numbers(o, "rpy", [0.0; 3])?,
            }),
        }
    }

    fn link(&self, n: Node<'_, '_>) -> Result<Link, String> {
        let name = self.required(n, "name")?.to_string();
        let inertial = match self.child(n, "inertial") {
            None => Inertial::default(),
            Some(i) => {
                let mass = self.number(self.required_child(i, "mass")?, "value")?;
                let inertia = match self.child(i, "inertia") {
                    None => Inertia::default(),
                    Some(t) => Inertia {
                        ixx: self.number(t, "ixx")?,
                        ixy: self.number(t, "ixy")?,
                        ixz: self.number(t, "ixz")?,
                        iyy: self.number(t, "iyy")?,
                        iyz: self.number(t, "iyz")?,
                        izz: self.number(t, "izz")?,
                    },
                };
                Inertial {
                    origin: self.origin(i)?,
                    mass,
                    inertia,
                }
            }
        };
        Ok(Link { name, inertial })
    }

    fn joint(&self, n: Node<'_, '_>) -> Result<Joint, String> {
        let name = self.required(n, "name")?.to_string();
        let ty = self.required(n, "type")?;
        let joint_type = JointType::ALL
            .into_iter()
            .find(|t| t.name() == ty)
            .ok_or_else(|| {
                format!(
                    "{}: joint '{name}' has the type '{ty}'; a URDF joint type is one of {}",
                    self.at(n),
                    JointType::ALL.map(JointType::name).join(", ")
                )
            })?;
        let link_of = |tag: &str| -> Result<String, String> {
            Ok(self
                .required(self.required_child(n, tag)?, "link")?
                .to_string())
        };
        let parent = link_of("parent")?;
        let child = link_of("child")?;
        let axis = match self.child(n, "axis") {
            None => [1.0, 0.0, 0.0],
            Some(a) => self.numbers(a, "xyz", [1.0, 0.0, 0.0])?,
        };
        let limit = match self.child(n, "limit") {
            None => Limit::default(),
            Some(l) => {
                let inf = if self.unbounded_default {
                    f64::INFINITY
                } else {
                    0.0
                };
                Limit {
                    lower: self.numbers(l, "lower", [-inf])?[0],
                    upper: self.numbers(l, "upper", [inf])?[0],
                }
            }
        };
        let mimic = match self.child(n, "mimic") {
            None => None,
            Some(m) => Some(self.required(m, "joint")?.to_string()),
        };
        Ok(Joint {
            name,
            joint_type,
            origin: self.origin(n)?,
            parent,
            child,
            axis,
            limit,
            mimic,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_elements_and_defaults() {
        let u = parse(
            r#"<?xml version="1.0"?>
<robot name="r">
  <link name="a"/>
  <link name="b">
    <visual><geometry><box size="1 1 1"/></geometry></visual>
    <inertial><origin xyz="0 0 0.1"/><mass value="2"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/></inertial>
  </link>
  <joint name="j" type="revolute">
    <parent link="a"/><child link="b"/><origin rpy="0 0 1.5"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>"#,
        )
        .unwrap();
        assert_eq!(u.name, "r");
        assert_eq!(u.links[0].inertial, Inertial::default());
        assert_eq!(u.links[1].inertial.mass, 2.0);
        assert_eq!(u.links[1].inertial.origin.xyz, [0.0, 0.0, 0.1]);
        assert_eq!(u.links[1].inertial.inertia.izz, 3.0);
        let j = &u.joints[0];
        assert_eq!(j.joint_type, JointType::Revolute);
        assert_eq!((j.parent.as_str(), j.child.as_str()), ("a", "b"));
        assert_eq!(j.origin.rpy, [0.0, 0.0, 1.5]);
        assert_eq!(j.axis, [0.0, 0.0, 1.0]);
        assert_eq!((j.limit.lower, j.limit.upper), (-1.0, 1.0));
        assert_eq!(j.mimic, None);
    }

    #[test]
    fn errors_are_located() {
        let cases = [
            ("<robot><link name=\"a\"></robot>", "line 1, column"),
            ("<robo/>", "root element is <robo>"),
            ("<robot>\n<link/></robot>", "line 2, column 1: <link> has no 'name'"),
            (
                "<robot>\n <joint name=\"j\" type=\"hinge\"/></robot>",
                "line 2, column 2: joint 'j' has the type 'hinge'",
            ),
            (
                "<robot><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/></joint></robot>",
                "has no <child> element",
            ),
            (
                "<robot><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/>\n<origin xyz=\"0 x 0\"/></joint></robot>",
                "line 2, column 1: <origin xyz=\"0 x 0\">: 'x' is not a number",
            ),
            (
                "<robot><link name=\"a\"><inertial><mass value=\"1 2\"/></inertial></link></robot>",
                "more than 1 numbers",
            ),
            (
                "<robot><link name=\"a\"><inertial><origin xyz=\"1 2\"/><mass value=\"1\"/></inertial></link></robot>",
                "2 number(s) where 3 are needed",
            ),
            (
                "<robot><link name=\"a\"><inertial/></link></robot>",
                "<inertial> has no <mass> element",
            ),
        ];
        for (xml, want) in cases {
            let e = parse(xml).unwrap_err();
            assert!(e.contains(want), "{xml}: {e}");
        }
    }
}
