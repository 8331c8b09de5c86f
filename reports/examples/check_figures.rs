//! `cargo run --release -p rled-reports --example check_figures -- DIR…`: run the figure
//! checker over every `*.svg` in the directories given; exit 1 if any figure fails.

fn main() {
    let mut bad = 0;
    let mut n = 0;
    for dir in std::env::args().skip(1) {
        let mut paths: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{dir}: {e}"))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "svg"))
            .collect();
        paths.sort();
        for p in paths {
            n += 1;
            let svg = std::fs::read_to_string(&p).unwrap_or_default();
            let problems = rled_reports::check::check_svg(&svg);
            if !problems.is_empty() {
                bad += 1;
                println!("{}:", p.display());
                for m in problems {
                    println!("  {m}");
                }
            }
        }
    }
    println!("{bad} of {n} figures fail the checker");
    if bad > 0 {
        std::process::exit(1);
    }
}
