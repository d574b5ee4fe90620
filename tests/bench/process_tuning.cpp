#include "tests/bench/process_tuning.hpp"
namespace tubeguard::bench {
void tune_process() {}
}
