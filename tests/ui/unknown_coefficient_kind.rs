frechet::potential! {
    pub struct Bad {
        c: per_triple,
    }
    density = c * |r|^2;
}

fn main() {}
