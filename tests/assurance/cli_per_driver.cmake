# safescad-validate --perception per-driver: the table has the paired comparison, the JSON
# every journey's prediction and calibration, --calibration-out one perception file per
# driver that safescad-synth evaluate reads (so a controller can be synthesised for that
# driver), and misuse of the calibration options is refused by name.
file(REMOVE_RECURSE ${OUT})
file(MAKE_DIRECTORY ${OUT})
execute_process(COMMAND ${VALIDATE} --journeys 3 --journey 600 --analyser rules --seed 4 --takeover-window 600
                        --perception per-driver --calibration-rounds 1 --calibration-segment 30
                        --calibration-out ${OUT} --json ${OUT}/r.json
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "safescad-validate --perception per-driver failed (${rc}): ${err}")
endif()
string(FIND "${out}" "paired comparison (per-driver hold models" at)
if(at EQUAL -1)
  message(FATAL_ERROR "the table lacks the paired comparison:\n${out}")
endif()
file(READ ${OUT}/r.json j)
string(JSON np LENGTH "${j}" paired predicted_per_journey)
string(JSON nm LENGTH "${j}" paired models_per_journey)
string(JSON seed GET "${j}" paired models_per_journey 2 seed)
if(NOT np EQUAL 3 OR NOT nm EQUAL 3 OR NOT seed EQUAL 6)
  message(FATAL_ERROR "paired JSON: ${np} predictions, ${nm} models, third seed ${seed}")
endif()
foreach(s 4 5 6)
  if(NOT EXISTS ${OUT}/driver-${s}.json)
    message(FATAL_ERROR "no per-driver model ${OUT}/driver-${s}.json")
  endif()
endforeach()
execute_process(COMMAND ${SYNTH} evaluate --controller 0,0,5,6,7,1,2,2,5,0,5,1,7,5,6,1 --confusion ${OUT}/driver-5.json
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "safescad-synth evaluate does not read the per-driver model (${rc}): ${err}")
endif()
string(FIND "${out}" "\"hold\"" at)
if(at EQUAL -1)
  message(FATAL_ERROR "safescad-synth evaluate did not use the hold model:\n${out}")
endif()
execute_process(COMMAND ${VALIDATE} --journeys 2 --journey 60 --calibration-model step
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
string(FIND "${err}" "--calibration-model needs --perception per-driver" at)
if(rc EQUAL 0 OR at EQUAL -1)
  message(FATAL_ERROR "--calibration-model without per-driver: rc ${rc}, ${err}")
endif()
execute_process(COMMAND ${VALIDATE} --journeys 2 --journey 60 --perception per-driver --redraw-rate 1
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
string(FIND "${err}" "--redraw-rate" at)
if(rc EQUAL 0 OR at EQUAL -1)
  message(FATAL_ERROR "--redraw-rate with per-driver: rc ${rc}, ${err}")
endif()
execute_process(COMMAND ${VALIDATE} --journeys 2 --journey 60 --perception nosuch.json
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
string(FIND "${err}" "--perception nosuch.json: no such file" at)
if(rc EQUAL 0 OR at EQUAL -1)
  message(FATAL_ERROR "--perception of a missing file: rc ${rc}, ${err}")
endif()
