frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = sum(j) sum(j) c * <d(r, j), d(r, j)>;
}

fn main() {}
