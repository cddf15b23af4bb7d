// Analytical derivatives of RNEA and ABA, and the kinematics of every frame, as CasADi
// functions (see exporter.hpp).
#include "exporter.hpp"

#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>

namespace ffspace_sx
{
  void export_derivatives_and_frames(const Model & model, Functions & out)
  {
    typedef Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic> MatrixXs;
    const ADModel ad_model = model.template cast<SX>();
    const int nq = model.nq, nv = model.nv, nf = model.nframes;
    const SX q = SX::sym("q", nq), v = SX::sym("v", nv), a = SX::sym("a", nv),
             tau = SX::sym("tau", nv);
    const auto q_ad = eigen_vector(q), v_ad = eigen_vector(v), a_ad = eigen_vector(a),
               tau_ad = eigen_vector(tau);

    {
      ADData data(ad_model);
      pinocchio::computeRNEADerivatives(ad_model, data, q_ad, v_ad, a_ad);
      out["rnea_derivatives"] = ::casadi::Function(
        "rnea_derivatives", {q, v, a},
        {to_sx(data.dtau_dq), to_sx(data.dtau_dv), symmetrised_upper(data.M)}, {"q", "v", "a"},
        {"dtau_dq", "dtau_dv", "dtau_da"});
    }
    {
      ADData data(ad_model);
      MatrixXs da_dq = MatrixXs::Zero(nv, nv), da_dv = MatrixXs::Zero(nv, nv),
               da_dtau = MatrixXs::Zero(nv, nv);
      pinocchio::computeABADerivatives(ad_model, data, q_ad, v_ad, tau_ad, da_dq, da_dv, da_dtau);
      out["aba_derivatives"] = ::casadi::Function(
        "aba_derivatives", {q, v, tau}, {to_sx(da_dq), to_sx(da_dv), symmetrised_upper(da_dtau)},
        {"q", "v", "tau"}, {"da_dq", "da_dv", "da_dtau"});
    }
    {
      // every frame at once; Python picks the columns of the frame it needs (CasADi keeps
      // only the part of the graph an output depends on)
      ADData data(ad_model);
      pinocchio::forwardKinematics(ad_model, data, q_ad, v_ad);
      pinocchio::updateFramePlacements(ad_model, data);
      SX p = SX::zeros(3, nf), R = SX::zeros(3, 3 * nf), vel = SX::zeros(6, nf);
      for (int k = 0; k < nf; ++k)
      {
        p(::casadi::Slice(), k) = to_sx(data.oMf[k].translation());
        R(::casadi::Slice(), ::casadi::Slice(3 * k, 3 * k + 3)) = to_sx(data.oMf[k].rotation());
        vel(::casadi::Slice(), k) = to_sx(
          pinocchio::getFrameVelocity(
            ad_model, data, pinocchio::FrameIndex(k), pinocchio::LOCAL_WORLD_ALIGNED)
            .toVector());
      }
      out["frame_placements"] =
        ::casadi::Function("frame_placements", {q}, {p, R}, {"q"}, {"p", "R"});
      out["frame_velocities"] =
        ::casadi::Function("frame_velocities", {q, v}, {vel}, {"q", "v"}, {"v_frame"});
    }
    {
      ADData data(ad_model);
      pinocchio::computeJointJacobians(ad_model, data, q_ad);
      pinocchio::updateFramePlacements(ad_model, data);
      SX J = SX::zeros(6, nv * nf);
      for (int k = 0; k < nf; ++k)
      {
        MatrixXs J_frame = MatrixXs::Zero(6, nv);
        pinocchio::getFrameJacobian(
          ad_model, data, pinocchio::FrameIndex(k), pinocchio::LOCAL_WORLD_ALIGNED, J_frame);
        J(::casadi::Slice(), ::casadi::Slice(nv * k, nv * (k + 1))) = to_sx(J_frame);
      }
      out["frame_jacobians"] = ::casadi::Function("frame_jacobians", {q}, {J}, {"q"}, {"J"});
    }
  }
} // namespace ffspace_sx
