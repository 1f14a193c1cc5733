//! JUnit XML for CI: one `<testsuite>` per lab, one `<testcase>` per check, a `<failure>` carrying
//! the measured value, an `<error>` when the lab could not be checked at all.

use super::run::Outcome;

/// One lab's results as a test suite.
pub struct Suite<'a> {
    /// the lab file as given
    pub name: &'a str,
    pub cases: &'a [Outcome],
    /// why the lab could not be checked (invalid, over a limit)
    pub error: Option<&'a str>,
    /// wall time of the lab's run, seconds
    pub time_s: f64,
}

/// Escapes text for an XML attribute or element.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // XML 1.0 forbids most control characters even escaped
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => out.push('?'),
            c => out.push(c),
        }
    }
    out
}

/// The whole report as a JUnit XML document.
pub fn to_xml(suites: &[Suite]) -> String {
    let tests: usize = suites
        .iter()
        .map(|s| s.cases.len().max(s.error.is_some() as usize))
        .sum();
    let failures: usize = suites
        .iter()
        .map(|s| s.cases.iter().filter(|c| !c.pass).count())
        .sum();
    let errors = suites.iter().filter(|s| s.error.is_some()).count();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(&format!(
        "<testsuites name=\"clothlab check\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\">\n"
    ));
    for s in suites {
        let name = escape(s.name);
        let fails = s.cases.iter().filter(|c| !c.pass).count();
        x.push_str(&format!(
            "  <testsuite name=\"{name}\" tests=\"{}\" failures=\"{fails}\" errors=\"{}\" time=\"{:.3}\">\n",
            s.cases.len().max(s.error.is_some() as usize),
            s.error.is_some() as usize,
            s.time_s
        ));
        if let Some(e) = s.error {
            x.push_str(&format!(
                "    <testcase name=\"lab\" classname=\"{name}\">\n      <error message=\"{}\"/>\n    </testcase>\n",
                escape(e)
            ));
        }
        for c in s.cases {
            let case = escape(&format!("check[{}] at {}: {}", c.index, c.when, c.expect));
            if c.pass {
                x.push_str(&format!(
                    "    <testcase name=\"{case}\" classname=\"{name}\"/>\n"
                ));
            } else {
                let msg = escape(&format!("measured {}, bound {}", c.measured, c.bound));
                x.push_str(&format!(
                    "    <testcase name=\"{case}\" classname=\"{name}\">\n      <failure message=\"{msg}\">{msg}</failure>\n    </testcase>\n"
                ));
            }
        }
        x.push_str("  </testsuite>\n");
    }
    x.push_str("</testsuites>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_control_characters() {
        assert_eq!(
            escape("a < b && \"c\" > 'd'"),
            "a &lt; b &amp;&amp; &quot;c&quot; &gt; &apos;d&apos;"
        );
        assert_eq!(escape("x\u{1}y"), "x?y");
    }
}
