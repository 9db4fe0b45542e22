use genscan_fit::hierarchy::builtin;
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::{metrics, truth};

fn main() {
    let which = std::env::args().nth(1).unwrap_or("banana".into());
    let opt = std::env::args().nth(2).unwrap_or("lm".into());
    let (t, h) = match which.as_str() {
        "spoon" => (truth::spoon(), builtin::spoon()),
        "bowl" => (truth::bowl(), builtin::banana()),
        "spoonbanana" => (truth::spoon(), builtin::banana()),
        _ => (truth::banana(), builtin::banana()),
    };
    let pts = metrics::sample_random(&t, 15000, 1);
    let mut o = FitOptions::default();
    if opt == "cg" {
        o.optimizer = genscan_fit::optimize::Optimizer::ConjugateGradient;
    }
    if let Ok(k) = std::env::var("K") { o.smoothness_k = k.parse().unwrap(); }
    if std::env::var("P2P").is_ok() { o.final_residual = genscan_fit::objective::Residual::PointToPoint; }
    let r = Fitter::new(o).fit(&pts, &h).unwrap();
    for n in &r.tree {
        println!("{:?} d={:.5} C={:.5} it={} ev={} t={:.2}s params={} chosen={}", n.curves, n.d, n.cost, n.iterations, n.evaluations, n.seconds, n.parameters, n.chosen);
    }
    for s in &r.stages {
        println!("{} {:.2}s it={} ev={} d={:.5}", s.stage, s.seconds, s.iterations, s.evaluations, s.d);
    }
    println!("params {} total {:.2}s error {:.4}%", r.stats.parameters, r.stats.seconds, metrics::error_percent(&t, &r.model));
}
