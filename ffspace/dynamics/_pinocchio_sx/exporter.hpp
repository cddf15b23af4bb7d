// ffspace's exporter of Pinocchio's algorithms as CasADi functions: shared declarations.
//
// Built by ffspace.dynamics._pinocchio_build against the installed `pin` and `casadi`
// wheels.  The program is generic: it reads any model written by Python's
// `pin.Model.saveToText`, so one build serves every robot.  The algorithms are split
// over translation units (dynamics.cpp, derivatives.cpp, main.cpp) that compile in
// parallel; each instantiates Pinocchio's templates on casadi::SX.
#pragma once

#include <pinocchio/autodiff/casadi.hpp>
#include <pinocchio/multibody.hpp>

#include <map>
#include <string>

namespace ffspace_sx
{
  typedef ::casadi::SX SX;
  typedef pinocchio::Model Model;
  typedef pinocchio::ModelTpl<SX> ADModel;
  typedef ADModel::Data ADData;

  // name -> function; main.cpp writes each one to OUTDIR/<name>.casadi
  typedef std::map<std::string, ::casadi::Function> Functions;

  // crba, rnea (with the joint forces data.f and placements liMi), nle, aba,
  // computeCoriolisMatrix, centre of mass, centroidal momentum, integrate, difference
  void export_dynamics(const Model & model, Functions & out);

  // computeRNEADerivatives, computeABADerivatives, frame placements, velocities, Jacobians
  void export_derivatives_and_frames(const Model & model, Functions & out);

  // symbolic column vector and its Eigen copy
  inline Eigen::Matrix<SX, Eigen::Dynamic, 1> eigen_vector(const SX & sym)
  {
    Eigen::Matrix<SX, Eigen::Dynamic, 1> out(sym.size1());
    pinocchio::casadi::copy(sym, out);
    return out;
  }

  template<typename Derived>
  SX to_sx(const Eigen::MatrixBase<Derived> & m)
  {
    SX out(m.rows(), m.cols());
    pinocchio::casadi::copy(m.eval(), out);
    return out;
  }

  // Pinocchio's C++ CRBA (and the Minv of the ABA derivatives) fill the upper triangle only
  template<typename Matrix>
  SX symmetrised_upper(const Matrix & m)
  {
    Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic> full = m;
    full.template triangularView<Eigen::StrictlyLower>() =
      full.transpose().template triangularView<Eigen::StrictlyLower>();
    return to_sx(full);
  }
} // namespace ffspace_sx
