// One run of a campaign, to completion: the loop of `tubeguard run` on run `index`'s document,
// its record taken from the typed result and from what the run's samples fed the sweeps.
#pragma once

#include "api/run.hpp"
#include "campaign/campaign.hpp"
#include "campaign/record.hpp"

namespace tubeguard::campaign {

RunRecord run_campaign_run(const Campaign& c, long index, const api::RunHooks& hooks = {});

}  // namespace tubeguard::campaign
