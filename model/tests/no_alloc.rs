//! After warm-up, FK, Jacobians, frame queries, RNEA, nonlinear effects, gravity, CRBA and ABA
//! allocate nothing: a counting global allocator (counting only on this test's thread) proves it.

mod common;

use palmflow_alloc_count::{Counting, count};

use nalgebra::{Matrix6xX, Vector3};
use palmflow_model::{
    Data, PANDA_REFLECTED_INERTIA, ReferenceFrame, aba, crba, forward_kinematics, gravity, nonlinear_effects, rnea,
};

#[global_allocator]
static A: Counting = Counting;

#[test]
fn dynamics_and_kinematics_allocate_nothing_after_warm_up() {
    for model in [common::panda_with_disk().with_armature(&PANDA_REFLECTED_INERTIA).unwrap(), common::branched()] {
        let nv = model.nv();
        let mut data = Data::new(&model);
        let mut jac = Matrix6xX::zeros(nv);
        let frame = model.frames().last().map(|f| model.frame(&f.name).unwrap()).unwrap();
        let mut rng = common::Rng::new(7);
        let q = rng.configuration(&model);
        let v = rng.vector(nv, -1.0, 1.0);
        let a = rng.vector(nv, -1.0, 1.0);
        let p = Vector3::new(0.0, 0.0, 0.05);
        let mut sink = 0.0;
        let mut tick = |data: &mut palmflow_model::Data| {
            let mut kin = forward_kinematics(&model, data, &q, &v).unwrap();
            for rf in [ReferenceFrame::Local, ReferenceFrame::World, ReferenceFrame::LocalWorldAligned] {
                kin.point_jacobian(frame, &p, rf, &mut jac);
                sink += jac[(0, 0)];
                sink += kin.point_jdot_v(frame, &p, rf)[0];
                sink += kin.frame_velocity(frame, rf)[0];
            }
            sink += kin.frame_pose(frame).translation.x;
            sink += kin.frame_placement(frame).trans.x;
            sink += rnea(&model, data, &q, &v, &a).unwrap()[0];
            sink += nonlinear_effects(&model, data, &q, &v).unwrap()[0];
            sink += gravity(&model, data, &q).unwrap()[0];
            sink += crba(&model, data, &q).unwrap()[(0, 0)];
            sink += aba(&model, data, &q, &v, &a).unwrap()[0];
            // Bad input is also allocation-free.
            assert!(rnea(&model, data, &q[1..], &v, &a).is_err());
        };
        tick(&mut data); // warm-up
        let (_, n) = count(|| {
            for _ in 0..10 {
                tick(&mut data);
            }
        });
        assert_eq!(n, 0, "{}: {n} allocations in 10 ticks", model.name());
        assert!(sink.is_finite());
        // The counter works: an allocation is seen.
        assert!(count(|| drop(std::hint::black_box(vec![1u8; 16]))).1 >= 1);
    }
}
