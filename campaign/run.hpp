// One run of a campaign, to completion: the loop of `tubeguard run` on run `index`'s document,
// its record taken from the typed result and from what the run's samples fed the sweeps.
#pragma once

#include <functional>
#include <memory>

#include "api/run.hpp"
#include "campaign/campaign.hpp"
#include "campaign/record.hpp"

namespace tubeguard::campaign {

// `hooks.sample`, if given, sees every sample too (a dataset's samples file). `hold`, if given, is
// called with the run's scenario before its session is made, and what it returns kept until the run
// has ended (RunnerOptions::hold).
RunRecord run_campaign_run(
    const Campaign& c, long index, const api::RunHooks& hooks = {},
    const std::function<std::shared_ptr<void>(const api::Scenario&)>& hold = {});

}  // namespace tubeguard::campaign
