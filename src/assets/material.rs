//! Part materials: named presets (metals, coatings, plastics, rubber) or explicit
//! metallic-roughness values, each with the friction it gives against the finger pads. The same
//! material drives the dataset renderer, the cell camera and the physics.

use serde::Deserialize;

/// A part's surface: what the renderers draw and the friction the physics uses by default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartMaterial {
    /// The preset's name, or `custom`.
    pub name: &'static str,
    /// Linear base colour (for metals, the reflectance at normal incidence, F0).
    pub base_color: [f32; 3],
    /// 0 dielectric, 1 metal.
    pub metallic: f32,
    /// Perceptual roughness in [0.04, 1].
    pub roughness: f32,
    /// The range the dataset draws roughness from, per image.
    pub roughness_range: [f32; 2],
    /// Friction coefficient against the finger pads (used when `part.yaml` gives none).
    pub friction: f64,
}

/// Metals' base colours are measured F0 values (linear sRGB); dielectrics' are typical albedos.
/// Frictions are dry coefficients against polyurethane finger pads.
#[rustfmt::skip]
const PRESETS: &[PartMaterial] = &[
    //     name                 base colour           metallic roughness range   friction
    preset("brass",             [0.91, 0.78, 0.42],   1.0, 0.3,  [0.2, 0.4],   0.8),
    preset("steel",             [0.56, 0.57, 0.58],   1.0, 0.35, [0.25, 0.45], 0.6),
    preset("stainless_steel",   [0.63, 0.62, 0.60],   1.0, 0.25, [0.15, 0.35], 0.6),
    preset("aluminium",         [0.91, 0.92, 0.92],   1.0, 0.35, [0.25, 0.45], 0.6),
    preset("copper",            [0.95, 0.64, 0.54],   1.0, 0.3,  [0.2, 0.4],   0.7),
    preset("black_oxide_steel", [0.05, 0.05, 0.055],  0.7, 0.45, [0.35, 0.55], 0.6),
    preset("painted_metal",     [0.10, 0.22, 0.55],   0.0, 0.4,  [0.3, 0.5],   0.5),
    preset("abs",               [0.70, 0.70, 0.68],   0.0, 0.45, [0.35, 0.55], 0.5),
    preset("nylon",             [0.82, 0.80, 0.74],   0.0, 0.55, [0.45, 0.65], 0.4),
    preset("rubber",            [0.03, 0.03, 0.03],   0.0, 0.9,  [0.8, 1.0],   1.0),
];

const fn preset(
    name: &'static str,
    base_color: [f32; 3],
    metallic: f32,
    roughness: f32,
    roughness_range: [f32; 2],
    friction: f64,
) -> PartMaterial {
    PartMaterial {
        name,
        base_color,
        metallic,
        roughness,
        roughness_range,
        friction,
    }
}

/// The names `material:` accepts as a preset.
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|p| p.name).collect()
}

impl PartMaterial {
    /// A preset by name (`stainless-steel`, `Stainless Steel` and `aluminum` are accepted too).
    pub fn preset(name: &str) -> Option<Self> {
        let key = name.trim().to_ascii_lowercase().replace([' ', '-'], "_");
        let key = if key == "aluminum" {
            "aluminium".into()
        } else {
            key
        };
        PRESETS.iter().find(|p| p.name == key).copied()
    }

    /// Explicit values, checked: colour and metallic in [0, 1], roughness in [0.04, 1]. The
    /// dataset varies roughness by ±0.1 about the given value.
    pub fn custom(base_color: [f32; 3], metallic: f32, roughness: f32) -> Result<Self, String> {
        if !base_color.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(format!(
                "base_color {base_color:?}: expected three linear values in [0, 1]"
            ));
        }
        if !(0.0..=1.0).contains(&metallic) {
            return Err(format!("metallic {metallic}: expected a value in [0, 1]"));
        }
        if !(0.04..=1.0).contains(&roughness) {
            return Err(format!(
                "roughness {roughness}: expected a value in [0.04, 1]"
            ));
        }
        Ok(Self {
            name: "custom",
            base_color,
            metallic,
            roughness,
            roughness_range: [(roughness - 0.1).max(0.04), (roughness + 0.1).min(1.0)],
            friction: if metallic >= 0.5 { 0.6 } else { 0.5 },
        })
    }

    /// The renderer's material (plain albedo).
    pub fn render(&self) -> crate::camera::Material {
        crate::camera::Material {
            base_color: self.base_color,
            metallic: self.metallic,
            roughness: self.roughness,
            pattern: crate::camera::Pattern::Plain,
            pattern_scale: 1.0,
        }
    }
}

/// `material:` in `part.yaml`: a preset's name or explicit values.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub(crate) enum MaterialFile {
    /// `material: brass`
    Preset(String),
    /// `material: {base_color: [0.8, 0.05, 0.05], metallic: 0.0, roughness: 0.4}`
    Custom(CustomMaterialFile),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CustomMaterialFile {
    base_color: [f32; 3],
    #[serde(default)]
    metallic: f32,
    roughness: f32,
}

impl MaterialFile {
    /// The material, or what is wrong with it.
    pub(crate) fn resolve(&self) -> Result<PartMaterial, String> {
        match self {
            Self::Preset(name) => PartMaterial::preset(name).ok_or_else(|| {
                format!(
                    "unknown preset {name:?}: expected one of {}, or {{base_color, metallic, roughness}}",
                    preset_names().join(", ")
                )
            }),
            Self::Custom(c) => PartMaterial::custom(c.base_color, c.metallic, c.roughness),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_physically_plausible_and_brass_is_the_renderers_brass() {
        for name in preset_names() {
            let m = PartMaterial::preset(name).expect("preset");
            assert!(m.roughness >= m.roughness_range[0] && m.roughness <= m.roughness_range[1]);
            assert!((0.0..=1.5).contains(&m.friction), "{name}");
            if m.metallic == 1.0 {
                // Metals reflect at least 50 % at normal incidence in some channel.
                assert!(m.base_color.iter().any(|&c| c > 0.5), "{name}");
            }
        }
        assert_eq!(
            PartMaterial::preset("brass").map(|m| m.render()),
            Some(crate::camera::Material::brass())
        );
        assert!(PartMaterial::preset("Stainless Steel").is_some());
        assert!(PartMaterial::preset("aluminum").is_some());
        assert!(PartMaterial::preset("unobtainium").is_none());
        assert!(PartMaterial::custom([1.2, 0.0, 0.0], 0.0, 0.5).is_err());
        assert!(PartMaterial::custom([0.8, 0.05, 0.05], 0.0, 0.01).is_err());
    }
}
