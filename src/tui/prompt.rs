//! The editor's value prompt: one line of text with a cursor, started with the old value selected
//! so that typing replaces it, and the line-editing keys of a shell (readline's meanings).

/// What a key does to the line; `keymap` maps keys to these.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineEdit {
    /// insert a character at the cursor (replacing the selection)
    Insert(char),
    /// delete the character before the cursor (Backspace)
    DeleteBack,
    /// delete the character under the cursor (Delete)
    DeleteForward,
    /// delete from the line's start to the cursor (Ctrl-U)
    KillToStart,
    /// delete from the cursor to the line's end (Ctrl-K)
    KillToEnd,
    /// delete the whitespace-separated word before the cursor (Ctrl-W)
    KillWordBack,
    /// delete the alphanumeric word before the cursor (Alt-Backspace, Ctrl-Backspace)
    KillAlnumWordBack,
    Left,
    Right,
    /// Home, Ctrl-A
    Start,
    /// End, Ctrl-E
    End,
}

/// The text being typed, the cursor (a char index, 0..=len) and whether all of it is selected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LineInput {
    chars: Vec<char>,
    cursor: usize,
    /// the whole text is selected (as the prompt starts): typing or deleting replaces it all
    selected: bool,
}

impl LineInput {
    /// A prompt holding `old`, all selected, the cursor at its end.
    pub fn with_selected(old: &str) -> LineInput {
        let chars: Vec<char> = old.chars().collect();
        LineInput {
            cursor: chars.len(),
            selected: !chars.is_empty(),
            chars,
        }
    }

    /// A prompt holding `text`, nothing selected, the cursor at its end.
    pub fn new(text: &str) -> LineInput {
        LineInput {
            selected: false,
            ..LineInput::with_selected(text)
        }
    }

    pub fn text(&self) -> String {
        self.chars.iter().collect()
    }

    pub fn cursor(&self) -> usize {
        self.cursor
    }

    pub fn is_selected(&self) -> bool {
        self.selected
    }

    pub fn chars(&self) -> &[char] {
        &self.chars
    }

    pub fn apply(&mut self, edit: LineEdit) {
        use LineEdit::*;
        let was_selected = std::mem::replace(&mut self.selected, false);
        // With everything selected, any edit that types or deletes replaces the whole text;
        // the moves keep the text and only drop the selection.
        if was_selected && !matches!(edit, Left | Right | Start | End) {
            self.chars.clear();
            self.cursor = 0;
            if let Insert(c) = edit {
                self.insert(c);
            }
            return;
        }
        match edit {
            Insert(c) => self.insert(c),
            DeleteBack => {
                if self.cursor > 0 {
                    self.cursor -= 1;
                    self.chars.remove(self.cursor);
                }
            }
            DeleteForward => {
                if self.cursor < self.chars.len() {
                    self.chars.remove(self.cursor);
                }
            }
            KillToStart => {
                self.chars.drain(..self.cursor);
                self.cursor = 0;
            }
            KillToEnd => self.chars.truncate(self.cursor),
            KillWordBack => self.kill_back_while(char::is_whitespace),
            KillAlnumWordBack => self.kill_back_while(|c| !c.is_alphanumeric()),
            Left => self.cursor = self.cursor.saturating_sub(1),
            Right => self.cursor = (self.cursor + 1).min(self.chars.len()),
            Start => self.cursor = 0,
            End => self.cursor = self.chars.len(),
        }
    }

    fn insert(&mut self, c: char) {
        self.chars.insert(self.cursor, c);
        self.cursor += 1;
    }

    /// Deletes backwards from the cursor: first the separators (`is_sep`), then the word before
    /// them, as readline's unix-word-rubout (whitespace) and backward-kill-word (non-alphanumeric).
    fn kill_back_while(&mut self, is_sep: impl Fn(char) -> bool) {
        let mut from = self.cursor;
        while from > 0 && is_sep(self.chars[from - 1]) {
            from -= 1;
        }
        while from > 0 && !is_sep(self.chars[from - 1]) {
            from -= 1;
        }
        self.chars.drain(from..self.cursor);
        self.cursor = from;
    }

    /// The first char shown when `width` columns show the line and the cursor (one column for a
    /// cursor past the end): the line scrolls so that the cursor stays in sight.
    pub fn scroll_for(&self, width: usize) -> usize {
        let width = width.max(1);
        // the cursor's cell counts: at the end it is one past the text
        (self.cursor + 1).saturating_sub(width)
    }
}

#[cfg(test)]
mod tests {
    use super::LineEdit::*;
    use super::*;

    fn after(start: LineInput, edits: &[LineEdit]) -> (String, usize) {
        let mut l = start;
        for &e in edits {
            l.apply(e);
        }
        (l.text(), l.cursor())
    }

    fn typed(s: &str) -> Vec<LineEdit> {
        s.chars().map(Insert).collect()
    }

    #[test]
    fn typing_replaces_the_selected_old_value() {
        let (text, cursor) = after(LineInput::with_selected("0.2"), &typed("20000"));
        assert_eq!((text.as_str(), cursor), ("20000", 5));
    }

    #[test]
    fn a_move_keeps_the_old_value_and_drops_the_selection() {
        let mut edits = vec![Left];
        edits.extend(typed("5"));
        // "0.2" with the cursor before "2": 0.52
        assert_eq!(
            after(LineInput::with_selected("0.2"), &edits),
            ("0.52".into(), 3)
        );
        let mut edits = vec![End];
        edits.extend(typed("5"));
        assert_eq!(
            after(LineInput::with_selected("0.2"), &edits),
            ("0.25".into(), 4)
        );
        let mut edits = vec![Start];
        edits.extend(typed("-"));
        assert_eq!(
            after(LineInput::with_selected("0.2"), &edits),
            ("-0.2".into(), 1)
        );
    }

    #[test]
    fn deleting_the_selection_empties_the_line() {
        for e in [
            DeleteBack,
            DeleteForward,
            KillToStart,
            KillWordBack,
            KillAlnumWordBack,
        ] {
            assert_eq!(
                after(LineInput::with_selected("5000.0"), &[e]),
                (String::new(), 0),
                "{e:?}"
            );
        }
    }

    #[test]
    fn deletions_act_at_the_cursor() {
        let l = || LineInput::new("0.220000");
        assert_eq!(after(l(), &[Left, Left, DeleteBack]), ("0.22000".into(), 5));
        assert_eq!(after(l(), &[Start, DeleteForward]), (".220000".into(), 0));
        assert_eq!(after(l(), &[DeleteForward]), ("0.220000".into(), 8));
        assert_eq!(after(l(), &[Start, DeleteBack]), ("0.220000".into(), 0));
        assert_eq!(
            after(l(), &[Left, Left, Left, KillToStart]),
            ("000".into(), 0)
        );
        assert_eq!(
            after(l(), &[Start, Right, Right, KillToEnd]),
            ("0.".into(), 2)
        );
    }

    #[test]
    fn word_kills_stop_where_readline_stops() {
        let l = || LineInput::new("[0.5, 1.25]");
        // Ctrl-W: back over spaces, then to the previous space.
        assert_eq!(after(l(), &[KillWordBack]), ("[0.5, ".into(), 6));
        assert_eq!(after(l(), &[KillWordBack, KillWordBack]), ("".into(), 0));
        // Alt-Backspace: back over punctuation, then over letters and digits.
        assert_eq!(after(l(), &[KillAlnumWordBack]), ("[0.5, 1.".into(), 8));
        assert_eq!(
            after(l(), &[KillAlnumWordBack, KillAlnumWordBack]),
            ("[0.5, ".into(), 6)
        );
    }

    #[test]
    fn the_cursor_stays_on_the_line() {
        assert_eq!(
            after(LineInput::new("ab"), &[Right, Right]),
            ("ab".into(), 2)
        );
        assert_eq!(
            after(LineInput::new("ab"), &[Left, Left, Left]),
            ("ab".into(), 0)
        );
        assert_eq!(
            after(LineInput::with_selected(""), &[DeleteBack]),
            ("".into(), 0)
        );
    }

    #[test]
    fn a_long_line_scrolls_to_keep_the_cursor_in_sight() {
        let mut l = LineInput::new("0123456789");
        assert_eq!(l.scroll_for(4), 7, "cursor past the end in the last column");
        l.apply(Start);
        assert_eq!(l.scroll_for(4), 0);
        assert_eq!(LineInput::new("01").scroll_for(4), 0);
    }
}
