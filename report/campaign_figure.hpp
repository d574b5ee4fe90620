// Figures of a campaign's summary (statistics over many runs), as render::Figure values:
// the co-design trade-off over the first grid axis, detection against false alarms per
// detector, and the distribution of detection delays. Pure functions of the summary, so the
// same summary draws the same PNG bytes.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "campaign/summary.hpp"
#include "render/figure.hpp"

namespace tubeguard::report {

// At most this many curves (combinations of the other axes' values) in the trade-off figure,
// and grid points (panels) in the others; the caption says when some are left out.
inline constexpr int kMaxCampaignCurves = 8;
inline constexpr int kMaxCampaignPanels = 6;
// The trade-off compares detection delays at this many false alarms an hour at most.
inline constexpr double kTradeoffFalseAlarms = 1.0;

// x: the first grid axis's values (numbers). Top: the mean detection delay over the runs it
// detected of the primary detector's setting (as configured or swept) with the shortest one
// among those with at most kTradeoffFalseAlarms false alarms an hour, with a bar from the
// median to the 90th percentile of those delays; bottom: the mean tracking cost (IAE). Both
// axes from 0. One curve per combination of the other axes' values. Throws
// render::RenderError("grid", ...) without a grid or when the first axis is not numeric at every
// point.
render::Figure tradeoff_figure(const campaign::CampaignSummary& summary);

// A panel per grid point: detection probability against false alarms per hour (log x), one
// curve per detector through its settings (as configured and swept), ordered by false-alarm
// rate. A setting without a false alarm is drawn at half an alarm over its attack-free hours,
// with an open marker over it (a series of its own after the detectors', unlabelled) as its x
// is a bound; the caption says so. One observed without attack-free time is left out. Throws
// render::RenderError("attack_free_hours", ...) when no setting has any.
render::Figure roc_figure(const campaign::CampaignSummary& summary);

// A panel per grid point: the empirical distribution of detection delays of each detector as
// configured, as the fraction of attacked runs detected within a delay (so each curve tops out
// at its detection probability).
render::Figure delay_figure(const campaign::CampaignSummary& summary);

// The figures of a summary, by file name ("tradeoff.png"): those the campaign can have (a
// trade-off needs a numeric grid, a ROC attack-free time). A new figure is one row here.
std::vector<std::pair<std::string, render::Figure>> campaign_figures(
    const campaign::CampaignSummary& summary);
// The same as files, each drawn by `png` (the caller's renderer): what CampaignDir::finish writes.
std::vector<std::pair<std::string, std::string>> campaign_figure_files(
    const campaign::CampaignSummary& summary,
    const std::function<std::string(const render::Figure&)>& png);

}  // namespace tubeguard::report
