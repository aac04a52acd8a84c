frechet::potential! {
    pub struct Bad {
        c: per_axis,
    }
    density = sum(j) c[j] * |d(r, j)|^2 + |d(r, j)|^2;
}

fn main() {}
