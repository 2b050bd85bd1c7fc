//! `quadcore.Robot`: a quadruped loaded from a URDF, its standing stance, and
//! the rigid-body algorithms on numpy arrays.

use std::sync::Mutex;

use nalgebra::{DMatrix, Vector3};
use numpy::ndarray::{Array2, Array3};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use quadcore::model::config::{check_state, check_vector};
use quadcore::model::default_robot::{DEFAULT_ROBOT_URDF, DEFAULT_STANDING_JOINTS};
use quadcore::model::spatial::Pose;
use quadcore::model::{
    aba, center_of_mass, crba, forward_kinematics, nonlinear_effects, point_jacobian, rnea, Data,
    FootKinematics, Quadruped,
};
use serde_json::json;

use crate::convert::{array1, fixed, floats, matrix, to_py, value_error, vec3, Floats};

/// A quadruped robot: its model (joints in the order LF, RF, LH, RH x HAA,
/// HFE, KFE), the joint angles it stands on, and its dynamics.
///
/// Configurations follow the core: `q` (19) is the base position in the
/// world, its orientation quaternion (w, x, y, z) and the 12 joint angles;
/// `u` (18) is the base's linear velocity in the world frame, its angular
/// velocity in the base frame and the 12 joint rates. Generalized forces
/// are dual to `u` (base rows: a force in the world frame, a moment in the
/// base frame). The quaternion need not be unit: it is normalized.
#[pyclass(frozen, module = "quadcore")]
pub struct Robot {
    pub robot: Quadruped,
    pub joints: [f64; 12],
    pub is_default: bool,
    /// The URDF it was read from: what a copy (pickle, a Ray worker) is rebuilt from.
    urdf: String,
    data: Mutex<Scratch>,
}

struct Scratch {
    data: Data,
    feet: FootKinematics,
}

impl Robot {
    pub fn build(urdf: &str, joints: Option<[f64; 12]>, is_default: bool) -> PyResult<Robot> {
        let robot = Quadruped::from_urdf_str(urdf).map_err(value_error)?;
        let own = joints.or(is_default.then_some(DEFAULT_STANDING_JOINTS));
        let joints = robot.standing_joints(own);
        let height = robot.standing_height(&joints);
        if !height.is_finite() || height <= 0.0 {
            return Err(value_error(format!(
                "the robot cannot stand on these joints: standing height {height} m"
            )));
        }
        let data = Mutex::new(Scratch {
            data: Data::new(&robot.model),
            feet: FootKinematics::new(&robot.model),
        });
        Ok(Robot {
            robot,
            joints,
            is_default,
            urdf: urdf.to_string(),
            data,
        })
    }

    pub fn default_robot() -> PyResult<Robot> {
        Self::build(DEFAULT_ROBOT_URDF, None, true)
    }

    fn scratch(&self) -> std::sync::MutexGuard<'_, Scratch> {
        // A panic mid-call leaves only scratch buffers behind, which every
        // algorithm overwrites: a poisoned lock is still usable.
        self.data.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// `q` checked (and `u` when given) and its quaternion normalized.
    fn state(&self, q: &Floats<'_>, u: Option<&Floats<'_>>) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let model = &self.robot.model;
        let mut q = floats(q);
        let u = u.map(floats);
        check_state(model, &q, u.as_deref()).map_err(value_error)?;
        let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        q[3..7].iter_mut().for_each(|x| *x /= n);
        Ok((q, u.unwrap_or_default()))
    }

    fn velocity_sized(&self, name: &str, x: &Floats<'_>) -> PyResult<Vec<f64>> {
        let x = floats(x);
        check_vector(&self.robot.model, name, &x).map_err(value_error)?;
        Ok(x)
    }

    fn joints_arg(joints: Option<Floats<'_>>) -> PyResult<Option<[f64; 12]>> {
        joints
            .map(|j| fixed::<12>("standing_joints", &floats(&j)))
            .transpose()
    }
}

/// A result the state's numbers overflowed is refused, not returned with
/// infinities (as `quadctl dynamics` refuses it).
fn all_finite(name: &str, x: &[f64]) -> PyResult<()> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(value_error(format!(
            "the result {name} is not finite: the state's numbers overflow the model's arithmetic"
        )))
    }
}

fn pose_matrix<'py>(py: Python<'py>, p: &Pose) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((4, 4), |(r, c)| match (r, c) {
        (3, 3) => 1.0,
        (3, _) => 0.0,
        (r, 3) => p.trans[r],
        (r, c) => p.rot[(r, c)],
    })
    .into_pyarray(py)
    .into_any()
}

#[pymethods]
impl Robot {
    /// The embedded default robot (an ANYmal-C-class quadruped, 49.4 kg),
    /// standing on its own stance.
    #[staticmethod]
    fn default() -> PyResult<Robot> {
        Self::default_robot()
    }

    /// A robot from URDF text. It stands on `standing_joints` (12 angles)
    /// when given, else on the generic bent-knee stance found for any
    /// quadruped. A URDF that is no quadruped raises `ValueError`.
    #[staticmethod]
    #[pyo3(signature = (urdf, standing_joints=None))]
    fn from_urdf(urdf: &str, standing_joints: Option<Floats<'_>>) -> PyResult<Robot> {
        Self::build(urdf, Self::joints_arg(standing_joints)?, false)
    }

    /// A robot from a URDF file (a path), or `"default"` for the embedded
    /// robot, as `quadctl --robot` reads it.
    #[staticmethod]
    #[pyo3(signature = (path, standing_joints=None))]
    fn load(path: std::path::PathBuf, standing_joints: Option<Floats<'_>>) -> PyResult<Robot> {
        let joints = Self::joints_arg(standing_joints)?;
        if path.as_os_str() == "default" {
            return Self::build(DEFAULT_ROBOT_URDF, joints, true);
        }
        let text = std::fs::read_to_string(&path).map_err(|e| {
            value_error(format!("cannot read robot file '{}': {e}", path.display()))
        })?;
        Self::build(&text, joints, false)
            .map_err(|e| value_error(format!("{}: {e}", path.display())))
    }

    /// Rebuilds a pickled robot (see `__reduce__`).
    #[staticmethod]
    fn _from_state(urdf: &str, joints: Floats<'_>, is_default: bool) -> PyResult<Robot> {
        Self::build(
            urdf,
            Some(fixed::<12>("joints", &floats(&joints))?),
            is_default,
        )
    }

    /// Pickling sends the URDF and the stance: a Ray worker rebuilds the robot.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let r = slf.get();
        let ctor = py.get_type::<Robot>().getattr("_from_state")?;
        let args = (r.urdf.clone(), r.joints.to_vec(), r.is_default);
        PyTuple::new(py, [ctor, args.into_pyobject(py)?.into_any()])
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot('{}', {:.2} kg{})",
            self.robot.model.name,
            self.robot.model.total_mass(),
            if self.is_default { ", default" } else { "" }
        )
    }

    #[getter]
    fn name(&self) -> String {
        self.robot.model.name.clone()
    }

    /// Whether this is the embedded default robot.
    #[getter]
    fn is_default(&self) -> bool {
        self.is_default
    }

    /// The URDF text it was read from.
    #[getter]
    fn urdf(&self) -> String {
        self.urdf.clone()
    }

    #[getter]
    fn nq(&self) -> usize {
        self.robot.model.nq()
    }

    #[getter]
    fn nv(&self) -> usize {
        self.robot.model.nv()
    }

    #[getter]
    fn total_mass(&self) -> f64 {
        self.robot.model.total_mass()
    }

    /// Joint names in the core's order (LF, RF, LH, RH x HAA, HFE, KFE).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.robot.joint_names()
    }

    /// The moving bodies' names (the URDF link that starts each; the base first).
    #[getter]
    fn body_names(&self) -> Vec<String> {
        self.robot
            .model
            .bodies
            .iter()
            .map(|b| b.name.clone())
            .collect()
    }

    /// Every URDF link's name (fixed links included), for `frame_placements`.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.robot
            .model
            .frames
            .iter()
            .map(|f| f.name.clone())
            .collect()
    }

    /// The 12 joint angles it stands on.
    #[getter]
    fn standing_joints<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array1(py, &self.joints)
    }

    /// Base height above flat ground standing level on `standing_joints` (m).
    #[getter]
    fn standing_height(&self) -> f64 {
        self.robot.standing_height(&self.joints)
    }

    /// `q` of the robot standing level on its stance at the origin, the
    /// lowest foot `clearance` m above the ground.
    #[pyo3(signature = (clearance=0.0))]
    fn standing_configuration<'py>(
        &self,
        py: Python<'py>,
        clearance: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        crate::convert::finite("clearance", clearance)?;
        Ok(array1(
            py,
            &self.robot.standing_configuration(&self.joints, clearance),
        ))
    }

    /// What the loader understood (as `quadctl inspect --json`): legs with
    /// their joints (name, axis, limits, index in `q` and `u`), feet (link,
    /// offset, radius), masses, the stance.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut v = quadcore::model::report::robot_report(&self.robot);
        v["is_default"] = json!(self.is_default);
        v["standing_joints"] = json!(self.joints);
        v["standing_height"] = json!(self.robot.standing_height(&self.joints));
        to_py(py, &v)
    }

    /// The joint-space mass matrix `M(q)` (nv x nv, CRBA).
    fn mass_matrix<'py>(&self, py: Python<'py>, q: Floats<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (q, _) = self.state(&q, None)?;
        let mut s = self.scratch();
        let m = crba(&self.robot.model, &mut s.data, &q);
        all_finite("M", m.as_slice())?;
        Ok(matrix(py, m))
    }

    /// Inverse dynamics (RNEA): the generalized forces that give the
    /// accelerations `du` at `(q, u)`, gravity included.
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: Floats<'py>,
        u: Floats<'py>,
        du: Floats<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (q, u) = self.state(&q, Some(&u))?;
        let du = self.velocity_sized("du", &du)?;
        let mut s = self.scratch();
        let tau = rnea(&self.robot.model, &mut s.data, &q, &u, &du);
        all_finite("tau", tau)?;
        Ok(array1(py, tau))
    }

    /// Coriolis, centrifugal and gravity terms `h(q, u)` (RNEA at `du = 0`).
    fn nonlinear_effects<'py>(
        &self,
        py: Python<'py>,
        q: Floats<'py>,
        u: Floats<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (q, u) = self.state(&q, Some(&u))?;
        let mut s = self.scratch();
        let h = nonlinear_effects(&self.robot.model, &mut s.data, &q, &u);
        all_finite("h", h)?;
        Ok(array1(py, h))
    }

    /// Forward dynamics (ABA): the accelerations `du` that the generalized
    /// forces `tau` (nv: base wrench rows, then joint torques) give at `(q, u)`.
    fn aba<'py>(
        &self,
        py: Python<'py>,
        q: Floats<'py>,
        u: Floats<'py>,
        tau: Floats<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (q, u) = self.state(&q, Some(&u))?;
        let tau = self.velocity_sized("tau", &tau)?;
        let mut s = self.scratch();
        let ddu = aba(&self.robot.model, &mut s.data, &q, &u, &tau);
        all_finite("ddu", ddu)?;
        Ok(array1(py, ddu))
    }

    /// The centre of mass in the world frame (3).
    fn center_of_mass<'py>(&self, py: Python<'py>, q: Floats<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (q, _) = self.state(&q, None)?;
        let mut s = self.scratch();
        let c = center_of_mass(&self.robot.model, &mut s.data, &q);
        all_finite("com", c.as_slice())?;
        Ok(vec3(py, &c))
    }

    /// The centre of mass's Jacobian (3 x nv): `d com / dt = J u`.
    fn com_jacobian<'py>(&self, py: Python<'py>, q: Floats<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (q, _) = self.state(&q, None)?;
        let mut s = self.scratch();
        center_of_mass(&self.robot.model, &mut s.data, &q);
        all_finite("Jcom", s.data.com_jacobian.as_slice())?;
        Ok(matrix(py, &s.data.com_jacobian))
    }

    /// The four feet (LF, RF, LH, RH) at `(q, u)`: `position` (4, 3) in the
    /// world, translational `jacobian` (4, 3, nv) in the world, and `bias`
    /// (4, 3), `dJ u` (`u` zero when not given).
    #[pyo3(signature = (q, u=None))]
    fn feet<'py>(
        &self,
        py: Python<'py>,
        q: Floats<'py>,
        u: Option<Floats<'py>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let nv = self.robot.model.nv();
        let (q, mut u) = self.state(&q, u.as_ref())?;
        if u.is_empty() {
            u = vec![0.0; nv];
        }
        let mut guard = self.scratch();
        let s = &mut *guard;
        s.feet.update(&self.robot, &mut s.data, &q, &u);
        let f = &s.feet;
        let position = Array2::from_shape_fn((4, 3), |(k, i)| f.position[k][i]);
        let bias = Array2::from_shape_fn((4, 3), |(k, i)| f.bias[k][i]);
        let jacobian = Array3::from_shape_fn((4, 3, nv), |(k, i, j)| f.jacobian[k][(i, j)]);
        for (name, x) in [
            ("position", position.as_slice()),
            ("bias", bias.as_slice()),
            ("jacobian", jacobian.as_slice()),
        ] {
            all_finite(name, x.unwrap_or_default())?;
        }
        let d = PyDict::new(py);
        d.set_item("position", position.into_pyarray(py))?;
        d.set_item("jacobian", jacobian.into_pyarray(py))?;
        d.set_item("bias", bias.into_pyarray(py))?;
        Ok(d)
    }

    /// Forward kinematics: every URDF link's pose in the world at `q`, as
    /// 4 x 4 homogeneous matrices by link name (`frame_names`).
    fn frame_placements<'py>(
        &self,
        py: Python<'py>,
        q: Floats<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (q, _) = self.state(&q, None)?;
        let mut s = self.scratch();
        let model = &self.robot.model;
        forward_kinematics(model, &mut s.data, &q);
        let d = PyDict::new(py);
        for f in &model.frames {
            let p = s.data.x_world[f.body].compose(&f.placement);
            all_finite(&f.name, p.trans.as_slice())?;
            d.set_item(&f.name, pose_matrix(py, &p))?;
        }
        Ok(d)
    }

    /// The translational Jacobian (3 x nv, world frame) of the point
    /// `offset` (in the link's frame) of link `frame` at `q`.
    #[pyo3(signature = (q, frame, offset=None))]
    fn frame_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: Floats<'py>,
        frame: &str,
        offset: Option<Floats<'py>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (q, _) = self.state(&q, None)?;
        let model = &self.robot.model;
        let f = model
            .frame(frame)
            .ok_or_else(|| value_error(format!("the robot has no link '{frame}'")))?;
        let local = match offset {
            Some(o) => Vector3::from(fixed::<3>("offset", &floats(&o))?),
            None => Vector3::zeros(),
        };
        let in_body = f.placement.transform_point(&local);
        let mut s = self.scratch();
        forward_kinematics(model, &mut s.data, &q);
        let mut j = DMatrix::zeros(3, model.nv());
        point_jacobian(model, &s.data, f.body, &in_body, &mut j);
        all_finite("J", j.as_slice())?;
        Ok(matrix(py, &j))
    }

    /// Everything `quadctl dynamics` answers for one state: `M`, `h`,
    /// `tau` (RNEA of `du`), `ddu` (ABA of `tau`'s joint rows, no base
    /// wrench), `com`, `Jcom` and per foot `p`, `J`, `dJu`.
    #[pyo3(signature = (q, u, du=None))]
    fn dynamics<'py>(
        &self,
        py: Python<'py>,
        q: Floats<'py>,
        u: Floats<'py>,
        du: Option<Floats<'py>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let model = &self.robot.model;
        let (q, u) = self.state(&q, Some(&u))?;
        let du = match du {
            Some(du) => self.velocity_sized("du", &du)?,
            None => vec![0.0; model.nv()],
        };
        let mut guard = self.scratch();
        let s = &mut *guard;
        let m = crba(model, &mut s.data, &q).clone();
        let h = nonlinear_effects(model, &mut s.data, &q, &u).to_vec();
        let tau = rnea(model, &mut s.data, &q, &u, &du).to_vec();
        let mut joint_tau = tau.clone();
        joint_tau[..6].fill(0.0);
        let ddu = aba(model, &mut s.data, &q, &u, &joint_tau).to_vec();
        let com = center_of_mass(model, &mut s.data, &q);
        let jcom = s.data.com_jacobian.clone();
        s.feet.update(&self.robot, &mut s.data, &q, &u);
        for (name, x) in [
            ("M", m.as_slice()),
            ("h", &h),
            ("tau", &tau),
            ("ddu", &ddu),
            ("com", com.as_slice()),
            ("Jcom", jcom.as_slice()),
        ] {
            all_finite(name, x)?;
        }
        let feet = PyList::empty(py);
        for (k, leg) in self.robot.legs.iter().enumerate() {
            let f = &s.feet;
            all_finite("a foot's p, J or dJu", f.jacobian[k].as_slice())?;
            all_finite("a foot's p, J or dJu", f.position[k].as_slice())?;
            all_finite("a foot's p, J or dJu", f.bias[k].as_slice())?;
            let d = PyDict::new(py);
            d.set_item("leg", leg.id.name())?;
            d.set_item("p", vec3(py, &f.position[k]))?;
            d.set_item("J", matrix(py, &f.jacobian[k]))?;
            d.set_item("dJu", vec3(py, &f.bias[k]))?;
            feet.append(d)?;
        }
        let d = PyDict::new(py);
        d.set_item("M", matrix(py, &m))?;
        d.set_item("h", array1(py, &h))?;
        d.set_item("tau", array1(py, &tau))?;
        d.set_item("ddu", array1(py, &ddu))?;
        d.set_item("com", vec3(py, &com))?;
        d.set_item("Jcom", matrix(py, &jcom))?;
        d.set_item("feet", feet)?;
        Ok(d)
    }
}

/// The robot an argument names, the default robot for `None`.
pub fn robot_or_default(robot: Option<PyRef<'_, Robot>>) -> PyResult<RobotRef<'_>> {
    match robot {
        Some(r) => Ok(RobotRef::Given(r)),
        None => Ok(RobotRef::Default(Box::new(Robot::default_robot()?))),
    }
}

/// A robot borrowed from Python, or the default one made for the call.
pub enum RobotRef<'py> {
    Given(PyRef<'py, Robot>),
    Default(Box<Robot>),
}

impl std::ops::Deref for RobotRef<'_> {
    type Target = Robot;
    fn deref(&self) -> &Robot {
        match self {
            RobotRef::Given(r) => r,
            RobotRef::Default(r) => r,
        }
    }
}
