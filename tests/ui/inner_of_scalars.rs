frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * <r[0], r[1]>;
}

fn main() {}
