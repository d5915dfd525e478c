//! The single mapping from [`crate::Error`] to the Python exception hierarchy defined in
//! `flexjoint/errors.py` (bad input subclasses `ValueError`). Exhaustive by construction.

use crate::compare::CompareError;
use crate::design::DesignError;
use crate::diagnose::DiagnoseError;
use crate::frame::FrameError;
use crate::identify::IdentifyError;
use crate::io::IoError;
use crate::joint::JointError;
use crate::simulate::SimulateError;
use crate::solver::SolverError;
use crate::{Error, NumericalError};
use pyo3::prelude::*;

fn raise(class: &str, msg: String, attrs: &[(&str, Py<PyAny>)]) -> PyErr {
    Python::attach(|py| {
        let build = || -> PyResult<PyErr> {
            let cls = py.import("flexjoint.errors")?.getattr(class)?;
            let exc = cls.call1((msg.clone(),))?;
            for (k, v) in attrs {
                exc.setattr(*k, v.bind(py))?;
            }
            Ok(PyErr::from_value(exc))
        };
        build().unwrap_or_else(|e| e)
    })
}

pub fn input_error(msg: &str) -> PyErr {
    raise("InputError", msg.to_string(), &[])
}

/// The same exception class with `what: ` before its message (the argument it came from).
pub fn prefixed(err: PyErr, what: &str) -> PyErr {
    Python::attach(|py| {
        let v = err.value(py);
        let msg = v.str().map(|s| s.to_string()).unwrap_or_default();
        match v.get_type().call1((format!("{what}: {msg}"),)) {
            Ok(exc) => PyErr::from_value(exc),
            Err(_) => err,
        }
    })
}

/// Map a core error to its Python exception class, with structured attributes.
pub fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    Python::attach(|py| {
        let obj = |v: &dyn Fn(Python<'_>) -> PyResult<Py<PyAny>>| v(py).unwrap_or_else(|_| py.None());
        match &e {
            Error::Frame(f) => match f {
                FrameError::Mechanism { node, branch, dof, .. } => raise(
                    "MechanismError",
                    msg,
                    &[
                        ("node", obj(&|py| Ok(node.into_pyobject(py)?.into_any().unbind()))),
                        ("branch", obj(&|py| Ok(branch.into_pyobject(py)?.into_any().unbind()))),
                        ("dof", obj(&|py| Ok(dof.name().into_pyobject(py)?.into_any().unbind()))),
                    ],
                ),
                FrameError::Format { .. } => raise("FileFormatError", msg, &[]),
                FrameError::DuplicateId { .. }
                | FrameError::UnknownId { .. }
                | FrameError::NonPositiveProperty { .. }
                | FrameError::NonFinite { .. }
                | FrameError::NonPositiveValue { .. }
                | FrameError::ZeroLength { .. }
                | FrameError::OrientationParallel { .. }
                | FrameError::SameNodes { .. }
                | FrameError::BranchRequired { .. }
                | FrameError::BranchNotAllowed { .. }
                | FrameError::NotABranch { .. }
                | FrameError::Empty
                | FrameError::UnknownSensorSet { .. }
                | FrameError::BadCaseName { .. }
                | FrameError::FixedDof { .. }
                | FrameError::InsideFullJoint { .. }
                | FrameError::FullJointBranchTranslation { .. }
                | FrameError::RegionLength { .. }
                | FrameError::RegionLengthCount { .. }
                | FrameError::TooManyLoadEntries { .. } => raise("ModelError", msg, &[]),
                FrameError::FlatParameterCount { .. }
                | FrameError::JointParameterSets { .. }
                | FrameError::DofOutOfRange { .. } => raise("InputError", msg, &[]),
            },
            Error::Joint(j) => match j {
                JointError::TooFewBranches { .. }
                | JointError::BranchNotAttached { .. }
                | JointError::DuplicateBranch { .. }
                | JointError::UnlistedElement { .. }
                | JointError::ParameterCount { .. }
                | JointError::NonPositiveSpring { .. }
                | JointError::NotPositiveDefinite { .. }
                | JointError::UnknownSpring { .. }
                | JointError::RigidInCoupled { .. }
                | JointError::VacuousSpring { .. }
                | JointError::PerBranchCount { .. }
                | JointError::BadPerBranchValue { .. }
                | JointError::ZoneAndOffsets { .. }
                | JointError::TwoJointsAtNode { .. }
                | JointError::TooManyBranches { .. }
                | JointError::NotForFull { .. }
                | JointError::FullBranchEnd { .. }
                | JointError::NoConversion { .. }
                | JointError::FullUnsupported { .. }
                | JointError::NotJointable { .. }
                | JointError::NoJointableNode
                | JointError::FullNotConverted { .. }
                | JointError::NoNominalStiffness => raise("JointError", msg, &[]),
                // A name or a list given as an argument, not a property of a joint.
                JointError::UnknownModel { .. }
                | JointError::UnknownTarget { .. }
                | JointError::PerJointCount { .. }
                | JointError::ConversionArgument { .. } => raise("InputError", msg, &[]),
            },
            Error::Io(i) => match i {
                IoError::Read { .. } => raise("FileError", msg, &[]),
                IoError::Json { .. }
                | IoError::Csv { .. }
                | IoError::NotUtf8 { .. }
                | IoError::CovarianceChecksum { .. }
                | IoError::CovarianceStale { .. }
                | IoError::CovarianceSyntax { .. }
                | IoError::CovarianceShape { .. }
                | IoError::CovarianceEmpty { .. }
                | IoError::CovarianceNonFinite { .. }
                | IoError::CovarianceDiagonal { .. } => raise("FileFormatError", msg, &[]),
                IoError::CsvWrite { .. } | IoError::CovarianceWriteShape { .. } => raise("InputError", msg, &[]),
                IoError::CovarianceWrite { .. } => raise("NumericalError", msg, &[]),
            },
            Error::Identify(i) => match i {
                IdentifyError::NotIdentifiable { .. } => raise("IdentifiabilityError", msg, &[]),
                IdentifyError::FullJointStart { .. }
                | IdentifyError::InvalidOption { .. }
                | IdentifyError::UnknownSchedule { .. }
                | IdentifyError::FixedPointNotApplicable { .. }
                | IdentifyError::InadmissibleStart
                | IdentifyError::InadmissibleEstimate
                | IdentifyError::ResultShape { .. }
                | IdentifyError::ResultMatrixShape { .. }
                | IdentifyError::ResultUnknownName { .. }
                | IdentifyError::ResultStdWithheld { .. }
                | IdentifyError::ResultEntryWithheld { .. }
                | IdentifyError::ResultNotObject { .. }
                | IdentifyError::ResultMissingKeys { .. }
                | IdentifyError::ResultFormat { .. } => raise("InputError", msg, &[]),
                IdentifyError::ResultUnknownParameter { .. } => raise("JointError", msg, &[]),
                IdentifyError::NoReadings
                | IdentifyError::NoZone
                | IdentifyError::NoOffsetsToIdentify
                | IdentifyError::NoParameters
                | IdentifyError::TooFewReadings { .. }
                | IdentifyError::MissingSigma { .. }
                | IdentifyError::BadSigma { .. }
                | IdentifyError::NonFiniteReading { .. }
                | IdentifyError::UnknownCase { .. }
                | IdentifyError::DuplicateReading { .. }
                | IdentifyError::CovarianceShape { .. }
                | IdentifyError::CovarianceNotPositiveDefinite { .. }
                | IdentifyError::CovarianceNotSymmetric { .. }
                | IdentifyError::CovarianceNonFinite { .. } => raise("MeasurementError", msg, &[]),
            },
            Error::Compare(c) => match c {
                CompareError::Shape { .. }
                | CompareError::NonFinite { .. }
                | CompareError::NotSymmetric { .. }
                | CompareError::NotPositiveDefinite { .. }
                | CompareError::NoLoadedDofs
                | CompareError::Empty => raise("InputError", msg, &[]),
            },
            Error::Simulate(e) => match e {
                SimulateError::ZeroSigma { .. } => raise("MeasurementError", msg, &[]),
                SimulateError::UnknownJoint { .. } | SimulateError::UnknownBranch { .. } => {
                    raise("ModelError", msg, &[])
                }
                SimulateError::BadOption { .. }
                | SimulateError::JointRequired { .. }
                | SimulateError::TooManyCases { .. }
                | SimulateError::UnknownLayout { .. }
                | SimulateError::Averaging { .. } => raise("InputError", msg, &[]),
            },
            Error::Design(d) => match d {
                DesignError::UnknownNode { .. }
                | DesignError::SupportedDof { .. }
                | DesignError::InvalidChannel { .. }
                | DesignError::DuplicateChannel { .. }
                | DesignError::UnknownCase { .. }
                | DesignError::DuplicateCase { .. }
                | DesignError::NoCandidates { .. } => raise("DesignError", msg, &[]),
                DesignError::BudgetTooLarge { .. }
                | DesignError::TooManyCandidates { .. }
                | DesignError::BadOption { .. }
                | DesignError::BadRequest { .. }
                | DesignError::UnknownCandidate { .. } => raise("InputError", msg, &[]),
                DesignError::ZeroSigma { .. } => raise("MeasurementError", msg, &[]),
                DesignError::NoParameters => raise("MeasurementError", msg, &[]),
            },
            Error::Numerical(n) => match n {
                NumericalError::Overflow { .. } | NumericalError::NoConvergence { .. } => {
                    raise("NumericalError", msg, &[])
                }
            },
            Error::Solver(e) => match e {
                SolverError::UnknownOrdering { name } => raise(
                    "SolverError",
                    msg,
                    &[("ordering", obj(&|py| Ok(name.into_pyobject(py)?.into_any().unbind())))],
                ),
                SolverError::BadThreads { .. } | SolverError::BadThreadsEnv { .. } => raise("SolverError", msg, &[]),
                SolverError::Metis { .. } => raise("NumericalError", msg, &[]),
            },
            Error::Diagnose(d) => match d {
                DiagnoseError::UnknownOption { .. }
                | DiagnoseError::InvalidOption { .. }
                | DiagnoseError::SigmaCount { .. }
                | DiagnoseError::UnreadChannel { .. }
                | DiagnoseError::TestChannel { .. }
                | DiagnoseError::TestCase { .. }
                | DiagnoseError::UnknownFamily { .. }
                | DiagnoseError::CustomShape { .. }
                | DiagnoseError::CustomNotFinite { .. }
                | DiagnoseError::NotApplicable { .. } => raise("InputError", msg, &[]),
            },
        }
    })
}
