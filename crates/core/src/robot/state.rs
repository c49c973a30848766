//! The whole kinematic pipeline evaluated at one actuator state.

use nalgebra::{DMatrix, IsometryMatrix3, Matrix6xX};

use super::Robot;
use crate::actuation::{Actuation, ActuationError, ActuationJacobians};
use crate::kinematics::{BackbonePoint, ChainState, Shape};

/// Actuator values, the shapes they give, the chain's poses and the actuator Jacobian, kept consistent.
///
/// Build one per robot and call [`ArmState::set_actuators`] (or [`ArmState::set_shapes`]) each tick. An update
/// that fails leaves the previous state in place. After construction nothing allocates.
#[derive(Clone, Debug)]
pub struct ArmState {
    actuators: Vec<f64>,
    shapes: Vec<Shape>,
    chain: ChainState,
    jacobians: ActuationJacobians,
    /// Candidate state, committed by swapping once every step of an update has succeeded.
    next_actuators: Vec<f64>,
    next_shapes: Vec<Shape>,
    next_jacobians: ActuationJacobians,
    /// Shape-coordinate Jacobian of the last point asked for.
    point_shape_jacobian: Matrix6xX<f64>,
}

impl ArmState {
    /// A state for `robot`, initialised at its home shapes.
    pub fn new(robot: &Robot) -> Result<Self, ActuationError> {
        let n = robot.section_count();
        let mut state = ArmState {
            actuators: vec![0.0; 3 * n],
            shapes: vec![Shape::default(); n],
            chain: ChainState::new(&vec![Shape::default(); n]),
            jacobians: ActuationJacobians::new(n),
            next_actuators: vec![0.0; 3 * n],
            next_shapes: vec![Shape::default(); n],
            next_jacobians: ActuationJacobians::new(n),
            point_shape_jacobian: Matrix6xX::zeros(3 * n),
        };
        state.set_shapes(robot, &robot.home_shapes())?;
        Ok(state)
    }

    /// Evaluates at actuator values `q` (forward kinematics).
    pub fn set_actuators(&mut self, robot: &Robot, q: &[f64]) -> Result<(), ActuationError> {
        robot.drive.shapes(q, &mut self.next_shapes)?;
        self.next_jacobians.update(&robot.drive, &self.next_shapes, q)?;
        self.next_actuators.copy_from_slice(q);
        self.commit();
        Ok(())
    }

    /// Evaluates at section shapes (inverse actuation, then as [`ArmState::set_actuators`]).
    pub fn set_shapes(&mut self, robot: &Robot, shapes: &[Shape]) -> Result<(), ActuationError> {
        robot.drive.actuators(shapes, &mut self.next_actuators)?;
        self.next_jacobians.update(&robot.drive, shapes, &self.next_actuators)?;
        self.next_shapes.copy_from_slice(shapes);
        self.commit();
        Ok(())
    }

    fn commit(&mut self) {
        std::mem::swap(&mut self.actuators, &mut self.next_actuators);
        std::mem::swap(&mut self.shapes, &mut self.next_shapes);
        std::mem::swap(&mut self.jacobians, &mut self.next_jacobians);
        self.chain.update(&self.shapes);
    }

    /// Current actuator values.
    pub fn actuators(&self) -> &[f64] {
        &self.actuators
    }

    /// Current section shapes.
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// The chain's poses and shape-coordinate Jacobians.
    pub fn chain(&self) -> &ChainState {
        &self.chain
    }

    /// ∂shape/∂q (J_f2), 3n × m.
    pub fn shape_jacobian(&self) -> &DMatrix<f64> {
        &self.jacobians.shape_jacobian
    }

    /// Pose of a backbone point and its 6 × m Jacobian with respect to the actuator values (rows: linear then
    /// angular velocity in the base frame, per unit actuator rate). `out` is resized if it has the wrong width.
    pub fn point_jacobian(&mut self, at: BackbonePoint, out: &mut Matrix6xX<f64>) -> IsometryMatrix3<f64> {
        let pose = self.chain.point_jacobian(at, &mut self.point_shape_jacobian);
        if out.ncols() != self.actuators.len() {
            *out = Matrix6xX::zeros(self.actuators.len());
        }
        // A plain loop over the columns' slices: nalgebra's dynamic GEMM may allocate packing buffers, and the
        // sizes are tiny. J_f2 is block lower triangular (a section's shape moves with its own and the distal
        // sections' actuators), so the zero entries are skipped: the sums are those of the full product.
        let rows = self.point_shape_jacobian.ncols();
        let (js, jf2) = (self.point_shape_jacobian.as_slice(), self.jacobians.shape_jacobian.as_slice());
        let out = out.as_mut_slice();
        out.fill(0.0);
        for (column, f2) in out.chunks_exact_mut(6).zip(jf2.chunks_exact(rows)) {
            for (&f, j) in f2.iter().zip(js.chunks_exact(6)) {
                if f != 0.0 {
                    for (o, &j) in column.iter_mut().zip(j) {
                        *o += j * f;
                    }
                }
            }
        }
        pose
    }
}
