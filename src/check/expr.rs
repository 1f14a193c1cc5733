//! The expectation language of `[[check]]` tables: text → typed [`Expectation`], with the byte
//! offset of whatever is wrong so errors can name line and column in the lab file.
//!
//! Grammar (whitespace between tokens is free):
//!
//! ```text
//! expect := STAT OP NUMBER                       max_strain < 0.1, spring_breaks == 0
//!         | "diverged" | "not" "diverged"
//!         | POINT "within" VEC ".." VEC          point[0,49] within [-0.01,0.99,-0.01]..[0.01,1.01,0.01]
//!         | "rest" "before" NUMBER ["s"] ["with" "kinetic_energy" "<" NUMBER]
//! STAT   := NAME ("." NAME | "[" INT "]")*       any numeric key of `run --json`: stage.forces,
//!                                                spring_breaks_by_kind[0], points_inside, ...
//!         | POINT "." ("x" | "y" | "z")          point[0,49].y > 0.9
//! POINT  := "point" "[" INT "," INT "]"          grid index [i, j]
//! OP     := "<" | "<=" | ">" | ">=" | "==" | "!="
//! VEC    := "[" NUMBER "," NUMBER "," NUMBER "]"
//! ```

use std::fmt;

/// A comparison operator between a measured statistic and its bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

impl Op {
    pub fn symbol(self) -> &'static str {
        match self {
            Op::Lt => "<",
            Op::Le => "<=",
            Op::Gt => ">",
            Op::Ge => ">=",
            Op::Eq => "==",
            Op::Ne => "!=",
        }
    }
    /// A NaN measurement satisfies no bound, not even `!=`: a broken run never passes by accident.
    pub fn holds(self, measured: f64, bound: f64) -> bool {
        if measured.is_nan() {
            return false;
        }
        match self {
            Op::Lt => measured < bound,
            Op::Le => measured <= bound,
            Op::Gt => measured > bound,
            Op::Ge => measured >= bound,
            Op::Eq => measured == bound,
            Op::Ne => measured != bound,
        }
    }
}

/// Which statistic a comparison reads.
#[derive(Clone, Debug, PartialEq)]
pub enum Stat {
    /// a numeric key of the run's JSON, as a path: `max_strain`, `stage.forces`,
    /// `spring_breaks_by_kind[0]`
    Key(String),
    /// one coordinate (0 = x, 1 = y, 2 = z) of the point at grid index [i, j]
    Point { ij: [usize; 2], axis: usize },
}

impl fmt::Display for Stat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stat::Key(k) => f.write_str(k),
            Stat::Point { ij, axis } => {
                write!(f, "point[{},{}].{}", ij[0], ij[1], ["x", "y", "z"][*axis])
            }
        }
    }
}

/// A parsed expectation.
#[derive(Clone, Debug, PartialEq)]
pub enum Expectation {
    Compare {
        stat: Stat,
        op: Op,
        bound: f64,
    },
    /// `diverged` (true) or `not diverged` (false)
    Diverged(bool),
    /// the point at grid index `ij` lies in the axis-aligned box lo..hi (inclusive)
    Within {
        ij: [usize; 2],
        lo: [f64; 3],
        hi: [f64; 3],
    },
    /// the cloth comes to rest (kinetic energy below the threshold) no later than `before` seconds;
    /// `max_kinetic_energy` None means the default threshold (see `check::rest_threshold`)
    Rest {
        before: f64,
        max_kinetic_energy: Option<f64>,
    },
}

/// What is wrong with an expectation, and where: `offset` is a byte offset into the text.
#[derive(Clone, Debug, PartialEq)]
pub struct ParseError {
    pub offset: usize,
    pub message: String,
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Name(String),
    Num(f64),
    /// punctuation and operators: [ ] , . .. < <= > >= == !=
    Sym(&'static str),
    End,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::Name(n) => format!("`{n}`"),
            Tok::Num(x) => format!("number {x}"),
            Tok::Sym(s) => format!("`{s}`"),
            Tok::End => "end of expectation".to_string(),
        }
    }
}

fn tokenize(text: &str) -> Result<Vec<(Tok, usize)>, ParseError> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        let start = i;
        if c.is_ascii_alphabetic() || c == b'_' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push((Tok::Name(text[start..i].to_string()), start));
        } else if c.is_ascii_digit()
            || ((c == b'-' || c == b'+')
                && b.get(i + 1)
                    .is_some_and(|d| d.is_ascii_digit() || *d == b'.'))
            || (c == b'.' && b.get(i + 1).is_some_and(u8::is_ascii_digit))
        {
            i += 1;
            while i < b.len() {
                let d = b[i];
                let exp_sign = (d == b'-' || d == b'+') && matches!(b[i - 1], b'e' | b'E');
                // `1..2` is a range, not the number `1.`
                let dot = d == b'.' && b.get(i + 1) != Some(&b'.');
                if d.is_ascii_digit() || dot || d == b'e' || d == b'E' || exp_sign {
                    i += 1;
                } else {
                    break;
                }
            }
            let s = &text[start..i];
            let x: f64 = s.parse().map_err(|_| ParseError {
                offset: start,
                message: format!("`{s}` is not a number"),
            })?;
            if !x.is_finite() {
                return Err(ParseError {
                    offset: start,
                    message: format!("`{s}` is not a finite number"),
                });
            }
            out.push((Tok::Num(x), start));
        } else {
            let two = text.get(i..i + 2).unwrap_or("");
            let sym = match two {
                "<=" => Some("<="),
                ">=" => Some(">="),
                "==" => Some("=="),
                "!=" => Some("!="),
                ".." => Some(".."),
                _ => None,
            };
            if let Some(s) = sym {
                i += 2;
                out.push((Tok::Sym(s), start));
                continue;
            }
            let sym = match c {
                b'<' => "<",
                b'>' => ">",
                b'[' => "[",
                b']' => "]",
                b',' => ",",
                b'.' => ".",
                b'=' => {
                    return Err(ParseError {
                        offset: start,
                        message: "`=` is not a comparison; write `==`".to_string(),
                    })
                }
                _ => {
                    let ch = text[i..].chars().next().unwrap_or('?');
                    return Err(ParseError {
                        offset: start,
                        message: format!("unexpected character `{ch}`"),
                    });
                }
            };
            i += 1;
            out.push((Tok::Sym(sym), start));
        }
    }
    out.push((Tok::End, text.len()));
    Ok(out)
}

struct Parser<'a> {
    toks: Vec<(Tok, usize)>,
    pos: usize,
    /// the known statistic names, for "unknown statistic" errors
    known: &'a [String],
    /// grid size, for point indices
    grid: [usize; 2],
}

impl Parser<'_> {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }
    fn offset(&self) -> usize {
        self.toks[self.pos].1
    }
    fn next(&mut self) -> (Tok, usize) {
        let t = self.toks[self.pos].clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }
    fn err<T>(&self, message: impl Into<String>) -> Result<T, ParseError> {
        Err(ParseError {
            offset: self.offset(),
            message: message.into(),
        })
    }
    fn expected<T>(&self, what: &str) -> Result<T, ParseError> {
        self.err(format!("expected {what}, found {}", self.peek().describe()))
    }
    fn sym(&mut self, s: &'static str) -> Result<(), ParseError> {
        if *self.peek() == Tok::Sym(s) {
            self.next();
            Ok(())
        } else {
            self.expected(&format!("`{s}`"))
        }
    }
    fn word(&mut self, w: &str) -> Result<(), ParseError> {
        if matches!(self.peek(), Tok::Name(n) if n == w) {
            self.next();
            Ok(())
        } else {
            self.expected(&format!("`{w}`"))
        }
    }
    fn is_word(&self, w: &str) -> bool {
        matches!(self.peek(), Tok::Name(n) if n == w)
    }
    fn number(&mut self) -> Result<f64, ParseError> {
        match self.peek() {
            Tok::Num(x) => {
                let x = *x;
                self.next();
                Ok(x)
            }
            _ => self.expected("a number"),
        }
    }
    fn index(&mut self, limit: usize, what: &str) -> Result<usize, ParseError> {
        let at = self.offset();
        let x = self.number()?;
        if x < 0.0 || x.fract() != 0.0 {
            return Err(ParseError {
                offset: at,
                message: format!("{what} must be a whole number >= 0, found {x}"),
            });
        }
        if x >= limit as f64 {
            return Err(ParseError {
                offset: at,
                message: format!("{what} {x} is outside the grid (0..{})", limit - 1),
            });
        }
        Ok(x as usize)
    }
    fn vec3(&mut self) -> Result<[f64; 3], ParseError> {
        self.sym("[")?;
        let x = self.number()?;
        self.sym(",")?;
        let y = self.number()?;
        self.sym(",")?;
        let z = self.number()?;
        self.sym("]")?;
        Ok([x, y, z])
    }
    fn point(&mut self) -> Result<[usize; 2], ParseError> {
        self.word("point")?;
        self.sym("[")?;
        let i = self.index(self.grid[0], "i")?;
        self.sym(",")?;
        let j = self.index(self.grid[1], "j")?;
        self.sym("]")?;
        Ok([i, j])
    }
    fn op(&mut self) -> Result<Op, ParseError> {
        let op = match self.peek() {
            Tok::Sym("<") => Op::Lt,
            Tok::Sym("<=") => Op::Le,
            Tok::Sym(">") => Op::Gt,
            Tok::Sym(">=") => Op::Ge,
            Tok::Sym("==") => Op::Eq,
            Tok::Sym("!=") => Op::Ne,
            _ => return self.expected("a comparison (<, <=, >, >=, ==, !=)"),
        };
        self.next();
        Ok(op)
    }
    fn end(&mut self) -> Result<(), ParseError> {
        if *self.peek() == Tok::End {
            Ok(())
        } else {
            self.expected("end of expectation")
        }
    }

    fn expectation(&mut self) -> Result<Expectation, ParseError> {
        if *self.peek() == Tok::End {
            return self.err("empty expectation; write e.g. `max_strain < 0.1`");
        }
        let e = if self.is_word("diverged") {
            self.next();
            Expectation::Diverged(true)
        } else if self.is_word("not") {
            self.next();
            self.word("diverged")?;
            Expectation::Diverged(false)
        } else if self.is_word("rest") {
            self.next();
            self.word("before")?;
            let at = self.offset();
            let before = self.number()?;
            if before <= 0.0 {
                return Err(ParseError {
                    offset: at,
                    message: format!("the time limit must be > 0 s, found {before}"),
                });
            }
            if self.is_word("s") {
                self.next();
            }
            let mut max_kinetic_energy = None;
            if self.is_word("with") {
                self.next();
                self.word("kinetic_energy")?;
                self.sym("<")?;
                let at = self.offset();
                let x = self.number()?;
                if x <= 0.0 {
                    return Err(ParseError {
                        offset: at,
                        message: format!("the kinetic energy threshold must be > 0 J, found {x}"),
                    });
                }
                max_kinetic_energy = Some(x);
            }
            Expectation::Rest {
                before,
                max_kinetic_energy,
            }
        } else if self.is_word("point") {
            let ij = self.point()?;
            if *self.peek() == Tok::Sym(".") {
                self.next();
                let axis = match self.peek() {
                    Tok::Name(n) if n == "x" => 0,
                    Tok::Name(n) if n == "y" => 1,
                    Tok::Name(n) if n == "z" => 2,
                    _ => return self.expected("`x`, `y` or `z`"),
                };
                self.next();
                let op = self.op()?;
                let bound = self.number()?;
                Expectation::Compare {
                    stat: Stat::Point { ij, axis },
                    op,
                    bound,
                }
            } else {
                self.word("within")?;
                let lo_at = self.offset();
                let lo = self.vec3()?;
                self.sym("..")?;
                let hi = self.vec3()?;
                if (0..3).any(|k| lo[k] > hi[k]) {
                    return Err(ParseError {
                        offset: lo_at,
                        message: "the box's first corner must be <= its second in x, y and z"
                            .to_string(),
                    });
                }
                Expectation::Within { ij, lo, hi }
            }
        } else {
            let stat = self.stat()?;
            let op = self.op()?;
            let bound = self.number()?;
            Expectation::Compare { stat, op, bound }
        };
        self.end()?;
        Ok(e)
    }

    fn stat(&mut self) -> Result<Stat, ParseError> {
        let start = self.offset();
        let mut path = match self.next() {
            (Tok::Name(n), _) => n,
            (t, at) => {
                return Err(ParseError {
                    offset: at,
                    message: format!(
                        "expected a statistic, `diverged`, `point[i,j]` or `rest`, found {}",
                        t.describe()
                    ),
                })
            }
        };
        loop {
            match self.peek() {
                Tok::Sym(".") => {
                    self.next();
                    match self.next() {
                        (Tok::Name(n), _) => {
                            path.push('.');
                            path.push_str(&n);
                        }
                        (t, at) => {
                            return Err(ParseError {
                                offset: at,
                                message: format!(
                                    "expected a name after `.`, found {}",
                                    t.describe()
                                ),
                            })
                        }
                    }
                }
                Tok::Sym("[") => {
                    self.next();
                    let k = self.index(usize::MAX, "index")?;
                    self.sym("]")?;
                    path.push_str(&format!("[{k}]"));
                }
                _ => break,
            }
        }
        if !self.known.contains(&path) {
            let hint =
                match crate::lab::schema::closest(&path, self.known.iter().map(String::as_str)) {
                    Some(c) => format!("did you mean `{c}`?"),
                    None => format!("known: {}", self.known.join(", ")),
                };
            return Err(ParseError {
                offset: start,
                message: format!("unknown statistic `{path}`; {hint}"),
            });
        }
        Ok(Stat::Key(path))
    }
}

/// Parses `text`. `known` lists the statistic paths that exist; `grid` is the cloth's [nx, ny].
pub fn parse(text: &str, known: &[String], grid: [usize; 2]) -> Result<Expectation, ParseError> {
    let toks = tokenize(text)?;
    Parser {
        toks,
        pos: 0,
        known,
        grid,
    }
    .expectation()
}

impl fmt::Display for Expectation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = |v: &[f64; 3]| format!("[{},{},{}]", v[0], v[1], v[2]);
        match self {
            Expectation::Compare { stat, op, bound } => write!(f, "{stat} {} {bound}", op.symbol()),
            Expectation::Diverged(true) => f.write_str("diverged"),
            Expectation::Diverged(false) => f.write_str("not diverged"),
            Expectation::Within { ij, lo, hi } => {
                write!(f, "point[{},{}] within {}..{}", ij[0], ij[1], v(lo), v(hi))
            }
            Expectation::Rest {
                before,
                max_kinetic_energy,
            } => {
                write!(f, "rest before {before} s")?;
                if let Some(x) = max_kinetic_energy {
                    write!(f, " with kinetic_energy < {x}")?;
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn known() -> Vec<String> {
        [
            "max_strain",
            "spring_breaks",
            "stage.forces",
            "spring_breaks_by_kind[0]",
            "min_y",
        ]
        .map(String::from)
        .to_vec()
    }
    fn p(text: &str) -> Result<Expectation, ParseError> {
        parse(text, &known(), [50, 50])
    }

    #[test]
    fn comparisons_of_statistics() {
        assert_eq!(
            p("max_strain < 0.1").unwrap(),
            Expectation::Compare {
                stat: Stat::Key("max_strain".into()),
                op: Op::Lt,
                bound: 0.1
            }
        );
        for (text, op) in [
            ("spring_breaks<=3", Op::Le),
            ("spring_breaks > 3", Op::Gt),
            ("spring_breaks >= 3", Op::Ge),
            ("spring_breaks == 3", Op::Eq),
            ("spring_breaks != 3", Op::Ne),
        ] {
            match p(text).unwrap() {
                Expectation::Compare { op: got, bound, .. } => {
                    assert_eq!((got, bound), (op, 3.0), "{text}")
                }
                other => panic!("{text}: {other:?}"),
            }
        }
        assert_eq!(
            p("stage.forces < 1e-2").unwrap().to_string(),
            "stage.forces < 0.01"
        );
        assert_eq!(
            p("spring_breaks_by_kind[0] == 0").unwrap().to_string(),
            "spring_breaks_by_kind[0] == 0"
        );
        assert_eq!(p("min_y > -0.5").unwrap().to_string(), "min_y > -0.5");
    }

    #[test]
    fn divergence_points_and_rest() {
        assert_eq!(p("diverged").unwrap(), Expectation::Diverged(true));
        assert_eq!(p(" not  diverged ").unwrap(), Expectation::Diverged(false));
        assert_eq!(
            p("point[0,49] within [-0.01,0.99,-0.01]..[0.01,1.01,0.01]").unwrap(),
            Expectation::Within {
                ij: [0, 49],
                lo: [-0.01, 0.99, -0.01],
                hi: [0.01, 1.01, 0.01]
            }
        );
        assert_eq!(
            p("point[3,4].y > 0.5").unwrap(),
            Expectation::Compare {
                stat: Stat::Point {
                    ij: [3, 4],
                    axis: 1
                },
                op: Op::Gt,
                bound: 0.5
            }
        );
        assert_eq!(
            p("rest before 2.5 s").unwrap(),
            Expectation::Rest {
                before: 2.5,
                max_kinetic_energy: None
            }
        );
        assert_eq!(
            p("rest before 3 with kinetic_energy < 0.01").unwrap(),
            Expectation::Rest {
                before: 3.0,
                max_kinetic_energy: Some(0.01)
            }
        );
    }

    #[test]
    fn errors_name_the_offset_and_what_is_wrong() {
        let e = |t: &str| p(t).unwrap_err();
        assert_eq!(
            e("max_strian < 0.1"),
            ParseError {
                offset: 0,
                message: "unknown statistic `max_strian`; did you mean `max_strain`?".into()
            }
        );
        assert_eq!(
            e("max_strain = 0.1"),
            ParseError {
                offset: 11,
                message: "`=` is not a comparison; write `==`".into()
            }
        );
        assert_eq!(
            e("max_strain < "),
            ParseError {
                offset: 13,
                message: "expected a number, found end of expectation".into()
            }
        );
        assert_eq!(
            e("max_strain 0.1"),
            ParseError {
                offset: 11,
                message: "expected a comparison (<, <=, >, >=, ==, !=), found number 0.1".into()
            }
        );
        assert_eq!(
            e("point[50,0] within [0,0,0]..[1,1,1]"),
            ParseError {
                offset: 6,
                message: "i 50 is outside the grid (0..49)".into()
            }
        );
        assert_eq!(
            e("point[0,0] within [1,0,0]..[0,1,1]").message,
            "the box's first corner must be <= its second in x, y and z"
        );
        assert_eq!(
            e("not diverged yet"),
            ParseError {
                offset: 13,
                message: "expected end of expectation, found `yet`".into()
            }
        );
        assert_eq!(
            e("").message,
            "empty expectation; write e.g. `max_strain < 0.1`"
        );
        assert_eq!(
            e("rest before 0").message,
            "the time limit must be > 0 s, found 0"
        );
        assert_eq!(
            e("max_strain < 1e999").message,
            "`1e999` is not a finite number"
        );
        assert_eq!(e("max_strain < 0.1 ?").message, "unexpected character `?`");
    }

    #[test]
    fn nan_never_satisfies_a_bound() {
        for op in [Op::Lt, Op::Le, Op::Gt, Op::Ge, Op::Eq, Op::Ne] {
            assert!(!op.holds(f64::NAN, 1.0), "{op:?}");
        }
        assert!(Op::Lt.holds(0.5, 1.0) && !Op::Lt.holds(1.0, 1.0) && Op::Le.holds(1.0, 1.0));
    }
}
