//! The vector level the kernels run at: detected once with the standard library, or forced with
//! `CLOTHLAB_SIMD`.

use std::sync::OnceLock;

/// The environment variable that forces a level.
pub const ENV: &str = "CLOTHLAB_SIMD";

/// A vector level, narrowest first; each includes what the ones below it need.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// what the compiler makes of the code for the baseline target
    Portable,
    /// AVX2 with FMA (the AVX2 spring loop fuses multiply-adds)
    Avx2,
    /// AVX-512F, with AVX2 and FMA
    Avx512,
}

impl Level {
    pub const ALL: [Level; 3] = [Level::Portable, Level::Avx2, Level::Avx512];

    /// The name `CLOTHLAB_SIMD` takes.
    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }

    /// How `clothlab bench` names it.
    pub fn label(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2 => "AVX2",
            Level::Avx512 => "AVX-512",
        }
    }

    /// Whether this CPU can run the level's kernels.
    pub fn supported(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma");
            match self {
                Level::Portable => true,
                Level::Avx2 => avx2,
                Level::Avx512 => avx2 && std::arch::is_x86_feature_detected!("avx512f"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Level::Portable
        }
    }

    /// The widest level this CPU has.
    pub fn widest() -> Level {
        *Level::ALL
            .iter()
            .rev()
            .find(|l| l.supported())
            .unwrap_or(&Level::Portable)
    }

    /// The level `value` (a `CLOTHLAB_SIMD` setting) asks for, if this CPU has it; empty is the
    /// widest.
    pub fn parse(value: &str) -> Result<Level, String> {
        let value = value.trim();
        if value.is_empty() {
            return Ok(Level::widest());
        }
        let names: Vec<_> = Level::ALL.iter().map(|l| l.name()).collect();
        let Some(&l) = Level::ALL.iter().find(|l| l.name() == value) else {
            return Err(format!(
                "{ENV}={value:?} is not a vector level: use one of {}",
                names.join(", ")
            ));
        };
        if !l.supported() {
            let have: Vec<_> = Level::ALL
                .iter()
                .filter(|l| l.supported())
                .map(|l| l.name())
                .collect();
            return Err(format!(
                "{ENV}={value}: this CPU lacks {} (it has {})",
                l.label(),
                have.join(", ")
            ));
        }
        Ok(l)
    }

    /// The level the environment asks for (`CLOTHLAB_SIMD`, else the widest).
    pub fn from_env() -> Result<Level, String> {
        match std::env::var(ENV) {
            Ok(v) => Level::parse(&v),
            Err(std::env::VarError::NotPresent) => Ok(Level::widest()),
            Err(std::env::VarError::NotUnicode(_)) => Err(format!("{ENV} is not valid UTF-8")),
        }
    }
}

/// The process's level, read once. The binary checks `CLOTHLAB_SIMD` at start
/// ([`Level::from_env`]) and reports a bad value as an error; a library user who sets one gets
/// the same message as a panic here.
pub fn level() -> Level {
    static LEVEL: OnceLock<Level> = OnceLock::new();
    *LEVEL.get_or_init(|| Level::from_env().unwrap_or_else(|e| panic!("{e}")))
}

/// The level the kernels run at, as `clothlab bench` reports it ("AVX-512", "AVX2" or
/// "portable"). Timings depend on it, and at AVX-512 the spring forces' last bits do too (its
/// inverse length comes from the hardware estimate).
pub fn vector_unit() -> &'static str {
    level().label()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_level_is_parsed_by_name_and_refused_when_unknown_or_missing() {
        assert_eq!(Level::parse(""), Ok(Level::widest()));
        assert_eq!(Level::parse("portable"), Ok(Level::Portable));
        assert_eq!(
            Level::parse("sse9"),
            Err(
                "CLOTHLAB_SIMD=\"sse9\" is not a vector level: use one of portable, avx2, avx512"
                    .to_string()
            )
        );
        for l in Level::ALL {
            match Level::parse(l.name()) {
                Ok(got) => assert!(got == l && l.supported()),
                Err(e) => {
                    assert!(!l.supported());
                    assert!(e.starts_with(&format!("CLOTHLAB_SIMD={}: this CPU lacks", l.name())));
                }
            }
        }
        assert!(Level::widest().supported());
    }
}
