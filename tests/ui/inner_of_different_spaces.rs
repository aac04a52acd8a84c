frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * <q, r>;
}

fn main() {}
