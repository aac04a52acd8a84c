frechet::potential! {
    pub struct Bad {
        c: per_axis,
    }
    density = sum(j) sum(k) c[j][k] * <d(r, j), d(r, k)>;
}

fn main() {}
