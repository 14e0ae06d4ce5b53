//! Reading a URDF file's text: bounded, UTF-8, nesting depth checked before the XML parser
//! runs, undeclared namespace prefixes declared, parse errors on one line.

use super::robot::UrdfError;
use rapier3d_urdf::urdf_rs;
use std::path::Path;

/// Deepest element nesting accepted in a URDF (real ones nest 4-6 deep); the XML parsers
/// underneath recurse per level, so an adversarial file must be refused before they run.
pub const MAX_XML_DEPTH: usize = 64;

/// Checks that no element of an XML text nests deeper than `max`, in one linear scan that
/// skips comments, CDATA, processing instructions and quoted attribute values.
/// The error names the line of the first element too deep.
pub fn check_xml_depth(text: &str, max: usize) -> Result<(), String> {
    let b = text.as_bytes();
    let mut depth = 0usize;
    let mut i = 0usize;
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |p| from + p + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, b">");
        } else {
            // An opening tag: find its end outside quoted values.
            let start = i;
            let mut quote = None;
            i += 1;
            while i < b.len() {
                match (quote, b[i]) {
                    (None, b'"' | b'\'') => quote = Some(b[i]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                i += 1;
            }
            let self_closing = i > 0 && i < b.len() && b[i - 1] == b'/';
            if !self_closing {
                depth += 1;
                if depth > max {
                    let line = 1 + b[..start].iter().filter(|&&c| c == b'\n').count();
                    return Err(format!(
                        "line {line}: elements nest more than {max} deep: expected a URDF \
                         (<robot> with <link> and <joint> elements a few levels deep)"
                    ));
                }
            }
            i += 1;
        }
    }
    Ok(())
}

/// Reads and parses a URDF file (bounded, UTF-8, nesting depth checked first).
pub(super) fn read_urdf(path: &Path) -> Result<urdf_rs::Robot, UrdfError> {
    let parse = |message: String| UrdfError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let text = crate::input::read_bounded(path, crate::input::cap::URDF).map_err(|source| {
        UrdfError::Read {
            path: path.to_path_buf(),
            cause: source,
        }
    })?;
    let text = String::from_utf8(text)
        .map_err(|_| parse("the file is not UTF-8 text (is it a binary file?)".into()))?;
    if text.trim().is_empty() {
        return Err(parse(
            "the file is empty: expected a <robot> element".into(),
        ));
    }
    check_xml_depth(&text, MAX_XML_DEPTH).map_err(parse)?;
    let text = declare_prefixes(&text);
    urdf_rs::read_from_string(&text).map_err(|e| parse(one_line(&e.to_string())))
}

/// Declares the namespace prefixes a URDF uses in element or attribute names without declaring
/// them (airo-models' UR5e has `drake:acceleration="…"`, its Robotiq `<drake:collision_filter_group>`,
/// and neither an `xmlns:drake`): ROS's own parser
/// ignores namespaces, the XML parser underneath refuses them, so each gets a placeholder
/// declaration on the `<robot>` element. A text with none is returned unchanged.
fn declare_prefixes(text: &str) -> std::borrow::Cow<'_, str> {
    let bytes = text.as_bytes();
    let mut prefixes: Vec<&str> = Vec::new();
    for (i, _) in text.match_indices(':') {
        // `<space>prefix:name=` inside a tag: an attribute name with a prefix.
        let start = text[..i]
            .rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
            .map_or(0, |s| s + 1);
        let (prefix, rest) = (&text[start..i], &text[i + 1..]);
        let name_len = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.'))
            .unwrap_or(rest.len());
        let before = start.checked_sub(1).map(|b| bytes[b]);
        let attr = before.is_some_and(|b| b.is_ascii_whitespace())
            && rest[name_len..].trim_start().starts_with('=');
        let tag = matches!(before, Some(b'<'))
            || (matches!(before, Some(b'/')) && start >= 2 && bytes[start - 2] == b'<');
        if (attr || tag)
            && name_len > 0
            && !prefix.is_empty()
            && prefix != "xmlns"
            && prefix != "xml"
        {
            let declared = text.contains(&format!("xmlns:{prefix}="));
            if !declared && !prefixes.contains(&prefix) {
                prefixes.push(prefix);
            }
        }
    }
    let in_comment = |i: usize| {
        let before = &text[..i];
        before
            .rfind("<!--")
            .is_some_and(|o| before.rfind("-->").is_none_or(|c| c < o))
    };
    let robot_tag = text.match_indices("<robot").find(|&(i, m)| {
        text[i + m.len()..].starts_with(|c: char| c.is_ascii_whitespace() || c == '>' || c == '/')
            && !in_comment(i)
    });
    let Some(at) = robot_tag.map(|(i, m)| i + m.len()) else {
        return text.into();
    };
    if prefixes.is_empty() {
        return text.into();
    }
    let decls: String = prefixes
        .iter()
        .map(|p| format!(" xmlns:{p}=\"urn:simrig:undeclared:{p}\""))
        .collect();
    format!("{}{decls}{}", &text[..at], &text[at..]).into()
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::declare_prefixes;

    #[test]
    fn undeclared_prefixes_in_element_and_attribute_names_are_declared_once() {
        let text = "<?xml version=\"1.0\"?>\n<!-- <robot in a comment -->\n<robot name=\"r\">\
                    <link name=\"a\" drake:acceleration=\"2.5\"/>\
                    <drake:group name=\"g\"><drake:member link=\"a\"/></drake:group></robot>";
        let out = declare_prefixes(text);
        assert_eq!(out.matches("xmlns:drake=").count(), 1, "{out}");
        assert!(out.contains("<robot xmlns:drake=\"urn:simrig:undeclared:drake\" name=\"r\">"));
        let robot: rapier3d_urdf::urdf_rs::Robot =
            rapier3d_urdf::urdf_rs::read_from_string(&out).expect("parses once declared");
        assert_eq!(robot.links.len(), 1);
        // Declared prefixes, `xmlns` and `xml` themselves, and colons in values stay as they are.
        let plain = "<robot name=\"r\" xmlns:x=\"u\" xml:lang=\"en\"><link name=\"a:b\" x:y=\"1\"/>\
                     <material name=\"m\"><texture filename=\"package://p/t.png\"/></material></robot>";
        assert!(matches!(
            declare_prefixes(plain),
            std::borrow::Cow::Borrowed(_)
        ));
    }
}
