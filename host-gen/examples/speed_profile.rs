//! A fixed, small workload for instruction-count comparisons under
//! `valgrind --tool=callgrind` (wall clocks on a shared machine are noisy).
//!
//! `cargo run --release -p host-gen --example speed_profile -- MODE [TARGET] [LOOKS]`:
//! `ig` forms LOOKS (default 18) amplitude IG images of TARGET (default avalon) at el 17,
//! az 0, 20, ... ([`ig_image`]); `igcol` the same by [`ig_image_by_columns`], `ighits`
//! hit by hit ([`image_from_hits`]); `cast` only casts their ray grids; `sal` forms LOOKS SA = 1 SAL images, `sal80` SA = 80 ones;
//! `salcast` only casts their refine-2 grids. Prints a checksum of the results, so two
//! builds can also be compared for identical output, and the loop's wall time (without
//! the scene build).

use host_gen::geometry::Look;
use host_gen::ig::{IgParams, ig_image, ig_image_by_columns, image_from_hits};
use host_gen::raycast::GridSpec;
use host_gen::sim::{SalParams, Simulator};
use host_gen::targets::builtin;

const MODES: [&str; 7] = ["ig", "igcol", "ighits", "cast", "sal", "sal80", "salcast"];

/// The usage line.
fn usage() -> String {
    format!(
        "usage: speed_profile [MODE] [TARGET] [LOOKS]; MODE one of {}",
        MODES.join(", ")
    )
}

/// A one-line error, the usage line, and exit status 2.
fn usage_error(msg: &str) -> ! {
    eprintln!("speed_profile: {msg}\n{}", usage());
    std::process::exit(2)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{}", usage());
        return;
    }
    let mode = args.first().map_or("ig", String::as_str);
    if !MODES.contains(&mode) {
        usage_error(&format!("unknown mode {mode:?}"));
    }
    let name = args.get(1).map_or("avalon", String::as_str);
    let looks: usize = match args.get(2) {
        None => 18,
        Some(s) => s
            .parse()
            .unwrap_or_else(|_| usage_error(&format!("looks {s:?}: expected a whole number"))),
    };
    let mesh = builtin(name).unwrap_or_else(|e| usage_error(&e.to_string()));
    let sim = Simulator::new(&mesh);
    let (mut sum, mut n) = (0u64, 0usize);
    let mut fold = |x: f64| sum = sum.rotate_left(5) ^ x.to_bits();
    let t = std::time::Instant::now();
    for k in 0..looks {
        let look = Look::new((20 * k) as f64 % 360.0, 17.0);
        match mode {
            "ig" => {
                let img = ig_image(sim.scene(), &mesh, look, &IgParams::default()).expect("ig");
                img.data.iter().for_each(|&x| fold(x));
            }
            "igcol" => {
                let img = ig_image_by_columns(sim.scene(), &mesh, look, &IgParams::default()).expect("ig");
                img.data.iter().for_each(|&x| fold(x));
            }
            "ighits" => {
                let p = IgParams::default();
                let g = sim.scene().cast_grid(look, &p.spec);
                let img = image_from_hits(&g.hits, g.a_ray, &mesh, look, &p).expect("ig").0;
                img.data.iter().for_each(|&x| fold(x));
            }
            "cast" | "salcast" => {
                let spec = if mode == "cast" {
                    GridSpec::ig()
                } else {
                    SalParams::sal().grid_spec()
                };
                let g = sim.scene().cast_grid(look, &spec);
                n += g.hits.len();
                for h in &g.hits {
                    fold(h.point.x + h.point.y + h.point.z + f64::from(h.tri));
                }
            }
            "sal" | "sal80" => {
                let sa = if mode == "sal" { 1 } else { 80 };
                let img = sim.image(look, &SalParams { sa, ..SalParams::sal() }).expect("sal");
                img.data.iter().for_each(|&x| fold(x));
            }
            _ => unreachable!("checked against MODES"),
        }
    }
    let ms = t.elapsed().as_secs_f64() * 1e3;
    println!("{mode} {name} {looks} looks: {n} hits, checksum {sum:016x}, {ms:.2} ms");
}
