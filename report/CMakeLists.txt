# The report figure: a run's samples (api::Trace) and a user's panel choices turned into a
# render::Figure. Between the contract and the renderer; shared by `tubeguard run --png`,
# `tubeguard plot` and GET /v1/sessions/{id}/plot.png so that all three draw alike. And the
# campaign figures: a campaign's summary (campaign::CampaignSummary) turned into render::Figures.
add_library(report STATIC campaign_figure.cpp figure.cpp)
target_include_directories(report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(report PUBLIC campaign_lib api render)
