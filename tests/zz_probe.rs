mod common;
use common::*;
use filippov::*;
use nalgebra::SVector;
#[test]
fn probe() {
    let roots = [0.29874521550372557, 0.30085072053174544, 0.8781170673947241];
    let a = [
        -roots[0] * roots[1] * roots[2],
        roots[0] * roots[1] + roots[0] * roots[2] + roots[1] * roots[2],
        -(roots[0] + roots[1] + roots[2]),
        1.0,
    ];
    let model = Closure::<3>::new(move |t, x, _m, dx| {
        dx[0] = a[1] + t * (2.0 * a[2] + t * 3.0 * a[3]);
        dx[1] = x[2];
        dx[2] = -x[1];
    })
    .with_guards(vec![Guard::observer("y").affine(vec![(0, 1.0)])], |_, _, x, _| x[0]);
    let sol = solve(
        &model,
        Method::Dop853,
        (0.0, 1.0),
        SVector::from([a[0], 0.0, 1.0]),
        &Options::default().rtol(1e-12).atol(1e-14),
    )
    .unwrap();
    println!("{:?}", sol.events.iter().map(|e| e.t).collect::<Vec<_>>());
}
