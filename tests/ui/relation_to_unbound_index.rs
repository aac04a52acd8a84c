frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = sum(j, k != m) c * <d(r, j), d(r, k)>;
}

fn main() {}
