frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = ;
}

fn main() {}
