// Synthetic input images (samples.cpp).
#pragma once
#include "felt.h"

namespace felt::samples {

Image flatImage(int w, int h, glm::vec3 linearColor);
// Squares of `cell` pixels alternating between two linear colours (the paper's Fig. 8 test).
Image checkerboard(int w, int h, int cell, glm::vec3 a, glm::vec3 b);
// A smooth, colourful, photo-like picture with edges at several scales (a stand-in for the mandrill).
Image photoLike(int w, int h);
// A flower cut out on a transparent background, its edge anti-aliased (partial alpha): the commonest
// real use, a logo or a character on transparency. The background's colour is white at alpha 0, so a
// reader that ignored alpha would show it.
Image cutout(int w, int h);
// "photo", "checker", "flat" or "cutout".
Image byName(const std::string& name, int w, int h);

}  // namespace felt::samples
