//! Reading the `key:value` tags of a knowledge document, and whether a
//! provision applies to a defect.

use twinvault_schema::record::{KnowledgeDoc, Threshold};

/// The values of the tags `key:…` of `doc`.
pub fn tag_values<'a>(doc: &'a KnowledgeDoc, key: &'a str) -> impl Iterator<Item = &'a str> + 'a {
    doc.applies_to
        .iter()
        .filter_map(move |t| t.strip_prefix(key).and_then(|rest| rest.strip_prefix(':')))
}

/// What a provision must fit: the defect and where it is.
#[derive(Clone, Copy, Debug, Default)]
pub struct Applicability<'a> {
    pub class: &'a str,
    pub material: &'a str,
    pub component: Option<&'a str>,
    pub exposure: Option<&'a str>,
    pub environment: Option<&'a str>,
}

impl Applicability<'_> {
    /// Whether `doc` applies: for each key it is tagged with, the defect's value is
    /// among the tagged ones (an unknown component or exposure does not fit a
    /// provision limited to some).
    pub fn admits(&self, doc: &KnowledgeDoc) -> bool {
        let fits = |key: &str, value: Option<&str>| {
            let mut tagged = tag_values(doc, key).peekable();
            tagged.peek().is_none() || value.is_some_and(|v| tagged.any(|t| t == v))
        };
        fits("class", Some(self.class))
            && fits("material", Some(self.material))
            && fits("component", self.component)
            && fits("exposure", self.exposure)
            && fits("environment", self.environment)
    }
}

/// Whether `value` satisfies `threshold`'s comparison.
pub fn holds(threshold: &Threshold, value: f64) -> bool {
    match threshold.comparator.as_str() {
        "<" => value < threshold.value,
        "<=" => value <= threshold.value,
        ">" => value > threshold.value,
        ">=" => value >= threshold.value,
        _ => false,
    }
}

/// The condition state an expert case records (`cs:N`).
pub fn case_condition_state(doc: &KnowledgeDoc) -> Option<u8> {
    tag_values(doc, "cs").next()?.parse().ok()
}

/// The provision ids an expert case cites (`cites:ID`).
pub fn case_cites(doc: &KnowledgeDoc) -> Vec<&str> {
    tag_values(doc, "cites").collect()
}
