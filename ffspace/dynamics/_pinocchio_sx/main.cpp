// ffspace-pinocchio-sx MODEL.txt OUTDIR
//
// Reads a model written by Python's pin.Model.saveToText, instantiates Pinocchio's
// algorithms on casadi::SX and saves each as OUTDIR/<name>.casadi (casadi.Function.load
// reads them back), then OUTDIR/manifest.txt: "nq nv njoints nframes" and one name a line.
// Exit status 2 on bad usage, 1 when the model cannot be read or an algorithm fails.
#include "exporter.hpp"

#include <pinocchio/serialization.hpp>

#include <exception>
#include <fstream>
#include <iostream>

int main(int argc, char ** argv)
{
  if (argc != 3)
  {
    std::cerr << "usage: " << argv[0] << " MODEL.txt OUTDIR\n";
    return 2;
  }
  const std::string model_path = argv[1], outdir = argv[2];
  try
  {
    ffspace_sx::Model model;
    model.loadFromText(model_path);
    ffspace_sx::Functions functions;
    ffspace_sx::export_dynamics(model, functions);
    ffspace_sx::export_derivatives_and_frames(model, functions);
    for (const auto & item : functions)
      item.second.save(outdir + "/" + item.first + ".casadi");
    std::ofstream manifest(outdir + "/manifest.txt");
    manifest << model.nq << " " << model.nv << " " << model.njoints << " " << model.nframes
             << "\n";
    for (const auto & item : functions)
      manifest << item.first << "\n";
    if (!manifest)
    {
      std::cerr << "cannot write " << outdir << "/manifest.txt\n";
      return 1;
    }
  }
  catch (const std::exception & error)
  {
    std::cerr << "ffspace-pinocchio-sx: " << model_path << ": " << error.what() << "\n";
    return 1;
  }
  return 0;
}
