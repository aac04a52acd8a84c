frechet::potential! {
    pub struct Bad {
        c: scalar,
        c: per_axis,
    }
    density = c * |r|^2;
}

fn main() {}
