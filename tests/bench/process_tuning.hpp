#pragma once
namespace tubeguard::bench {
void tune_process();
}
