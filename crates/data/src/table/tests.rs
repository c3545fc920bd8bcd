use super::*;

fn split(line: &str) -> Result<Vec<String>, &'static str> {
    let mut r = Vec::new();
    split_fields(line.as_bytes(), b',', &mut r)?;
    Ok(r.iter().map(|&(a, b)| line[a..b].to_owned()).collect())
}

fn read_with(path: &Path, threads: usize, block: usize, chunk: usize, plain: bool) -> Result<Trace, String> {
    let mut tr = Trace { source: path.display().to_string(), ..Default::default() };
    let par = Par { min_bytes: 0, block: Some(block), chunk, plain };
    let layout = scan(path, &mut Columns(&mut tr), threads, par).map_err(|e| e.to_string())?;
    tr.notes = layout.notes;
    Ok(tr)
}

/// Reading plain rows straight from the buffer, and in parallel, gives what reading
/// line by line gives: the same rows, and the same first error.
#[test]
fn parallel_and_plain_reading_give_the_same_rows_and_errors() {
    let dir = std::env::temp_dir().join(format!("hillfit-par-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut base: Vec<String> = vec!["time;x;length;force;stim".into()];
    for i in 0..400 {
        let row = match i % 9 {
            0 => format!("{};\"q;r\";{};{:e};1", i, i as f64 * 0.5, i as f64 * 3.0),
            4 => String::new(),
            _ => format!("{};{};{};{};0", i, i % 5, (i as f64 * 0.1).sin(), i * 7),
        };
        base.push(row);
    }
    let long_skipped = format!("650;{};1;2;0", "x".repeat(crate::lines::MAX_LINE));
    let faults: [&str; 15] = [
        "1;2;3;4;0",
        "x;1;2;3;0",
        "500;1;2\0;3;0",
        "600;1;2;3",
        "",
        "  ",
        "700;1;nan;3;0",
        "800;1;2;3;0;9",
        "5,5;1;2;3;0",
        "505;a\0b;1;2;0",
        "510;1;2;3;0\r511;1;2;3;0",
        &long_skipped,
        "520;\"q\";1;2;0",
        "530;1;1e3;2;0",
        "540;1;2;3;0\r",
    ];
    let mut state = 99u64;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 33) as usize
    };
    // Rows of one shape (fixed decimals), as most rigs write them: read by `same_shape`.
    let mut fixed: Vec<String> = vec!["time;x;length;force;stim".into()];
    for i in 0..400 {
        fixed.push(format!("{:06.1};{};{:.4};{:08.3};{}", i as f64 + 0.5, i % 10, (i as f64 * 0.01).sin(), i, i % 2));
    }
    for case in 0..120 {
        let mut lines = if case % 2 == 0 { fixed.clone() } else { base.clone() };
        let k = 60 + next() % 340;
        if case > 0 {
            lines[k] = faults[case % faults.len()].to_owned();
        }
        if case % 6 == 4 {
            // The shape of its neighbours, but not a number where one must end.
            let t = k as f64 - 0.5;
            lines[k] = [format!("{t:06.1};3;0.12x4;{k:08.3};1"), format!("{t:06.1};3;0.1234;{k:08.3};1x")]
                [case % 12 / 6]
                .clone();
        }
        if case % 10 == 7 {
            lines[k + 1] = "9".repeat(MAX_LINE_FOR_TEST);
        }
        if case % 4 == 1 {
            lines[0] = "time (ms);x;length [um];force;stim".into();
        }
        let eol = if case % 3 == 0 { "\r\n" } else { "\n" };
        let p = dir.join(format!("par{case}.csv"));
        std::fs::write(&p, lines.join(eol) + eol).unwrap();
        let want = read_with(&p, 1, 1 << 20, 1 << 17, false);
        for chunk in [64, 100, 4096, 1 << 17] {
            let got = read_with(&p, 1, 1 << 20, chunk, true);
            assert_eq!(got, want, "case {case}, line {k}, one thread, chunks of {chunk}");
        }
        for (threads, block) in [(2, 1), (2, 7), (3, 64), (2, 1000), (4, 333)] {
            let got = read_with(&p, threads, block, 1 << 17, true);
            assert_eq!(got, want, "case {case}, line {k}, {threads} threads, blocks of {block}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

const MAX_LINE_FOR_TEST: usize = crate::lines::MAX_LINE + 5;

#[test]
fn digit_runs() {
    for text in ["", "1", "12345678", "123456789012", "0000000001", "12a45678", "9.5", "99999999999999999999x"] {
        let b = format!("{text};;;;;;;;;");
        let (mut i, mut m) = (0, 0u64);
        let n = digits(b.as_bytes(), &mut i, &mut m);
        let want = text.bytes().take_while(u8::is_ascii_digit).count();
        assert_eq!((n, i), (want, want), "{text}");
        if want <= 19 {
            assert_eq!(m, text[..want].parse::<u64>().unwrap_or(0), "{text}");
        }
    }
    let mut p = 0;
    assert_eq!(fast_number(b"-12.5", &mut p, b'.'), Some(-12.5));
    assert_eq!(p, 5);
}

#[test]
fn fields_with_and_without_quotes() {
    assert_eq!(split("a,b,,c").unwrap(), ["a", "b", "", "c"]);
    assert_eq!(split("\"a,1\", \"b\" ,c").unwrap(), ["a,1", "b", "c"]);
    assert_eq!(split("\"x\"\"y\",").unwrap(), ["x\"\"y", ""]);
    assert!(split("\"open,1").is_err());
    assert!(split("\"a\"b,1").is_err());
}
