# Campaigns: a document expanded into runs, each run's record, the summary and its statistics,
# and the runner with its output folder. Between the contract and its users: `tubeguard campaign`
# (its Slurm shards link this, not the server), the service's campaign queue and the figures.
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)  # a dataset's samples files, gzip'd when large
add_library(campaign_lib STATIC campaign.cpp json_path.cpp settings.cpp observer.cpp run.cpp
  record.cpp cells.cpp runs_csv.cpp statistics.cpp summary.cpp folder.cpp runner.cpp dataset.cpp
  datasheet.cpp)
target_include_directories(campaign_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(campaign_lib PUBLIC api Threads::Threads PRIVATE ZLIB::ZLIB)
