use lidar2d_core::graph::*;
use std::io::BufRead;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let mut g = PoseGraph::new();
    for line in std::io::BufReader::new(std::fs::File::open(path).unwrap()).lines() {
        let line = line.unwrap();
        let t: Vec<&str> = line.split_whitespace().collect();
        let f = |i: usize| t[i].parse::<f64>().unwrap();
        match t[0] {
            "VERTEX_SE2" => { g.add_node([f(2), f(3), f(4)]).unwrap(); }
            "EDGE_SE2" => {
                let info = [[f(6), f(7), f(8)], [f(7), f(9), f(10)], [f(8), f(10), f(11)]];
                g.add_edge(t[1].parse().unwrap(), t[2].parse().unwrap(), [f(3), f(4), f(5)], info, EdgeKind::Odometry).unwrap();
            }
            _ => {}
        }
    }
    for it in 1..30 {
        let mut h = g.clone();
        let t = std::time::Instant::now();
        let r = h.optimize(&OptimizeOptions { max_iterations: it, ..Default::default() }).unwrap();
        println!("{it} {:?} {:.3} ms", r, t.elapsed().as_secs_f64() * 1e3);
        if r.converged { break; }
    }
}
