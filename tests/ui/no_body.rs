frechet::potential! {
    pub struct Bad {
        c: per_axis,
    }
    density = sum(j) c[j] * |d(s, j)|^2;
}

fn main() {}
