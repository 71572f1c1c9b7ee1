//! The object catalog, embedded from `mjcf/objects.toml` and validated here.

use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// The catalog file, embedded at compile time.
pub const OBJECTS_TOML: &str = include_str!("../../../mjcf/objects.toml");

/// MuJoCo geom type of an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectShape {
    /// `size[0]` is the radius.
    Sphere,
    /// `size` holds the three semi-axes.
    Ellipsoid,
    /// `size` holds the three half-sizes.
    Box,
}

impl ObjectShape {
    /// Every shape.
    pub const ALL: [ObjectShape; 3] = [ObjectShape::Sphere, ObjectShape::Ellipsoid, ObjectShape::Box];

    /// Its name in the catalog, plans and specs (what serde writes).
    pub fn as_str(self) -> &'static str {
        match self {
            ObjectShape::Sphere => "sphere",
            ObjectShape::Ellipsoid => "ellipsoid",
            ObjectShape::Box => "box",
        }
    }
}

/// One catalog object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectKind {
    /// Catalog name (`tennis`, `golf`, ...).
    pub name: String,
    /// Geom type.
    pub shape: ObjectShape,
    /// MuJoCo size (m).
    pub size: [f64; 3],
    /// Mass (kg).
    pub mass: f64,
    /// Thin-shell inertia (hollow ball).
    pub shell: bool,
    /// Sliding friction of the object's contacts.
    pub friction: f64,
    /// Where the object rests on the hand: `[lo, hi]` per world axis (m), relative to its nominal
    /// resting point; target positions are drawn from it.
    pub hold_region: [[f64; 2]; 3],
    /// What it is.
    pub note: String,
}

impl ObjectKind {
    /// Volume in m³.
    pub fn volume(&self) -> f64 {
        let [a, b, c] = self.size;
        match self.shape {
            ObjectShape::Sphere => 4.0 / 3.0 * std::f64::consts::PI * a * a * a,
            ObjectShape::Ellipsoid => 4.0 / 3.0 * std::f64::consts::PI * a * b * c,
            ObjectShape::Box => 8.0 * a * b * c,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectsFile {
    object: Vec<ObjectKind>,
}

fn parse_catalog(text: &str) -> Result<Vec<ObjectKind>, String> {
    let file: ObjectsFile = toml::from_str(text).map_err(|e| e.to_string())?;
    for o in &file.object {
        let n = if o.shape == ObjectShape::Sphere { 1 } else { 3 };
        if o.size[..n].iter().any(|s| *s <= 0.0) || o.mass <= 0.0 || o.friction <= 0.0 {
            return Err(format!("object `{}` needs positive size, mass and friction", o.name));
        }
        if o.hold_region
            .iter()
            .any(|[lo, hi]| lo.is_nan() || hi.is_nan() || lo > hi || lo.abs() > 0.2 || hi.abs() > 0.2)
        {
            return Err(format!("object `{}`: hold_region needs lo <= hi within 0.2 m of the resting point", o.name));
        }
    }
    Ok(file.object)
}

/// All catalog objects.
pub fn objects() -> &'static [ObjectKind] {
    static CATALOG: OnceLock<Vec<ObjectKind>> = OnceLock::new();
    CATALOG.get_or_init(|| match parse_catalog(OBJECTS_TOML) {
        Ok(o) => o,
        // Compiled in and checked by `catalog_is_valid`: reaching this is a build bug.
        Err(e) => panic!("mjcf/objects.toml: {e}"),
    })
}

/// The object a command or an environment uses when none is named (the study's tennis ball).
pub const DEFAULT_OBJECT: &str = "tennis";

/// The object called `name`.
pub fn find(name: &str) -> Option<&'static ObjectKind> {
    objects().iter().find(|o| o.name == name)
}

/// Object names in catalog order.
pub fn names() -> impl Iterator<Item = &'static str> {
    objects().iter().map(|o| o.name.as_str())
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_shape_is_named_as_serde_writes_it() {
        for shape in ObjectShape::ALL {
            assert_eq!(serde_json::to_value(shape).expect("json"), shape.as_str());
        }
    }

    #[test]
    fn the_default_object_is_in_the_catalog() {
        assert!(super::find(super::DEFAULT_OBJECT).is_some());
    }

    use super::*;

    #[test]
    fn catalog_is_valid() {
        let o = parse_catalog(OBJECTS_TOML).expect("catalog parses");
        assert_eq!(o.len(), 6);
    }

    #[test]
    fn study_balls_share_the_tennis_ball_density() {
        let density = |n: &str| find(n).map(|o| o.mass / o.volume()).expect(n);
        for name in ["golf", "softball", "ellipsoid", "cube"] {
            assert!((density(name) / density("tennis") - 1.0).abs() < 0.01, "{name}");
        }
        assert!(density("golf_real") / density("tennis") > 4.0);
    }

    #[test]
    fn shapes_share_the_tennis_ball_volume() {
        let tennis = find("tennis").expect("tennis").volume();
        for name in ["ellipsoid", "cube"] {
            let v = find(name).expect(name).volume();
            assert!((v / tennis - 1.0).abs() < 0.01, "{name}: {v} vs {tennis}");
        }
    }
}
