// A number as a spec or model file writes it (value and source text), and the error of
// those files. Shared by spec.hpp and perception.hpp.
#pragma once
#include <stdexcept>
#include <string>

namespace safescad::synth {

/// A spec file that cannot be read or does not validate.
class SpecError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A number as written in the spec: its value and its source text ("1/900" or "0.2"), so
/// the PRISM export can reproduce it exactly.
struct Number {
  double value = 0;
  std::string text;
};
/// A computed value as a Number: its text is the shortest that reads back to it exactly.
Number number(double value);

}  // namespace safescad::synth
