// The all-in-one library voxdag::voxdag: every component (CMakeLists.txt) and, before main(),
// every codec that lives in its own component registered with the core registry. The link option
// --undefined=voxdag_all_components (set on the voxdag target's interface) keeps this object in
// every program that links voxdag::voxdag, static or shared.
#include "voxdag/image_codec.hpp"

extern "C" {
// The anchor symbol the link option names; its value is not used.
extern const int voxdag_all_components;
const int voxdag_all_components = 1;
}

namespace {

const bool kRegistered = [] {
  voxdag::register_image_codec();
  return true;
}();

}  // namespace
