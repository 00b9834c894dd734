//! Reading a measured table from a CSV file: a header row naming the columns, then one row per
//! measured command. The columns read (any order; others are ignored):
//!
//! | column | meaning |
//! |---|---|
//! | `pwm_us` or `command` | the command (ESC pulse width, µs) |
//! | `force_kgf`, or `force_n`, or `force` | thrust in kgf (× 9.80665 to N), or in N |
//! | `current_a` or `current` | A drawn by one thruster |
//!
//! Blue Robotics' T200 sheets (`data/t200/*.csv`) have this form.

use super::measured::Rows;

/// Standard gravity, N per kgf.
pub const KGF: f64 = 9.80665;

/// The rows of a CSV table, or why not, naming the line.
pub fn parse_rows(text: &str) -> Result<Rows, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines
        .next()
        .ok_or("is empty: it needs a header row and rows")?;
    let names: Vec<String> = header
        .split(',')
        .map(|h| h.trim().trim_matches('"').to_ascii_lowercase())
        .collect();
    let find = |choices: &[&str]| {
        choices
            .iter()
            .find_map(|c| names.iter().position(|n| n == c))
    };
    let command = find(&["pwm_us", "command"])
        .ok_or("has no command column (pwm_us or command) in its header row")?;
    let (force, scale) = match (find(&["force_kgf"]), find(&["force_n", "force"])) {
        (Some(i), _) => (i, KGF),
        (None, Some(i)) => (i, 1.0),
        (None, None) => {
            return Err(
                "has no force column (force_kgf, force_n or force) in its header row".into(),
            )
        }
    };
    let current = find(&["current_a", "current"])
        .ok_or("has no current column (current_a or current) in its header row")?;
    let mut rows = Rows {
        command: Vec::new(),
        force: Vec::new(),
        current: Vec::new(),
    };
    for (n, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let cell = |i: usize, what: &str| -> Result<f64, String> {
            let c = cells
                .get(i)
                .ok_or_else(|| format!("line {}: has no {what} cell", n + 1))?;
            c.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("line {}: {what} \"{c}\" is not a finite number", n + 1))
        };
        rows.command.push(cell(command, "command")?);
        rows.force.push(cell(force, "force")? * scale);
        rows.current.push(cell(current, "current")?);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_t200_columns_are_read_and_kgf_becomes_newtons() {
        let rows = parse_rows(
            "pwm_us,rpm,current_a,voltage_v,power_w,force_kgf\n1100,1,24.3,16,388,-4.0\n\n1500,0,0,16,0,0\n",
        )
        .unwrap();
        assert_eq!(rows.command, [1100.0, 1500.0]);
        assert_eq!(rows.force, [-4.0 * KGF, 0.0]);
        assert_eq!(rows.current, [24.3, 0.0]);
    }

    #[test]
    fn a_bad_cell_names_its_line() {
        let e = parse_rows("command,force_n,current_a\n1100,-3,1\n1500,x,0\n").unwrap_err();
        assert_eq!(e, "line 3: force \"x\" is not a finite number");
        let e = parse_rows("command,current_a\n").unwrap_err();
        assert!(e.contains("no force column"), "{e}");
    }
}
