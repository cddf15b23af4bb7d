// Mass matrix, inverse and forward dynamics, Coriolis matrix, centre of mass, momentum and
// the Lie-group maps of a model, as CasADi functions (see exporter.hpp).
#include "exporter.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace ffspace_sx
{
  void export_dynamics(const Model & model, Functions & out)
  {
    const ADModel ad_model = model.template cast<SX>();
    const int nq = model.nq, nv = model.nv, nj = model.njoints;
    const SX q = SX::sym("q", nq), v = SX::sym("v", nv), a = SX::sym("a", nv),
             tau = SX::sym("tau", nv), dv = SX::sym("dv", nv), q1 = SX::sym("q1", nq);
    const auto q_ad = eigen_vector(q), v_ad = eigen_vector(v), a_ad = eigen_vector(a),
               tau_ad = eigen_vector(tau), dv_ad = eigen_vector(dv), q1_ad = eigen_vector(q1);

    {
      ADData data(ad_model);
      pinocchio::crba(ad_model, data, q_ad);
      out["crba"] = ::casadi::Function("crba", {q}, {symmetrised_upper(data.M)}, {"q"}, {"M"});
    }
    {
      // the joint forces after RNEA (frame of each joint) and the parent-to-joint placements:
      // what the reaction wrench on the base is assembled from
      ADData data(ad_model);
      pinocchio::rnea(ad_model, data, q_ad, v_ad, a_ad);
      SX f = SX::zeros(6, nj - 1), R = SX::zeros(3, 3 * (nj - 1)), p = SX::zeros(3, nj - 1);
      for (int i = 1; i < nj; ++i)
      {
        f(::casadi::Slice(), i - 1) = to_sx(data.f[i].toVector());
        R(::casadi::Slice(), ::casadi::Slice(3 * (i - 1), 3 * i)) = to_sx(data.liMi[i].rotation());
        p(::casadi::Slice(), i - 1) = to_sx(data.liMi[i].translation());
      }
      out["rnea"] = ::casadi::Function(
        "rnea", {q, v, a}, {to_sx(data.tau), f, R, p}, {"q", "v", "a"},
        {"tau", "f", "liMi_R", "liMi_p"});
    }
    {
      ADData data(ad_model);
      pinocchio::nonLinearEffects(ad_model, data, q_ad, v_ad);
      out["nle"] = ::casadi::Function("nle", {q, v}, {to_sx(data.nle)}, {"q", "v"}, {"nle"});
    }
    {
      ADData data(ad_model);
      pinocchio::aba(ad_model, data, q_ad, v_ad, tau_ad);
      out["aba"] =
        ::casadi::Function("aba", {q, v, tau}, {to_sx(data.ddq)}, {"q", "v", "tau"}, {"a"});
    }
    {
      ADData data(ad_model);
      pinocchio::computeCoriolisMatrix(ad_model, data, q_ad, v_ad);
      out["coriolis"] = ::casadi::Function("coriolis", {q, v}, {to_sx(data.C)}, {"q", "v"}, {"C"});
    }
    {
      ADData data(ad_model);
      pinocchio::centerOfMass(ad_model, data, q_ad);
      out["com"] = ::casadi::Function("com", {q}, {to_sx(data.com[0])}, {"q"}, {"c"});
    }
    {
      ADData data(ad_model);
      pinocchio::computeCentroidalMomentum(ad_model, data, q_ad, v_ad);
      out["centroidal_momentum"] = ::casadi::Function(
        "centroidal_momentum", {q, v}, {to_sx(data.hg.toVector()), to_sx(data.com[0])},
        {"q", "v"}, {"hg", "com"});
    }
    {
      Eigen::Matrix<SX, Eigen::Dynamic, 1> q_next(nq), dq(nv);
      pinocchio::integrate(ad_model, q_ad, dv_ad, q_next);
      out["integrate"] =
        ::casadi::Function("integrate", {q, dv}, {to_sx(q_next)}, {"q", "dv"}, {"q_next"});
      pinocchio::difference(ad_model, q_ad, q1_ad, dq);
      out["difference"] =
        ::casadi::Function("difference", {q, q1}, {to_sx(dq)}, {"q0", "q1"}, {"dv"});
    }
  }
} // namespace ffspace_sx
