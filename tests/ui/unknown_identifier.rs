frechet::potential! {
    pub struct Bad {
        c: per_axis,
    }
    density = sum(j) c[j] * |d(r, j)| * stiffness;
}

fn main() {}
