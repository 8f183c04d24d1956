from services.sim.script_upload import parse_program, split_programs

SCRIPT = """def rtde_control():
    global reg_offset_float = # float register offset
24
    global reg_offset_int = # int register offset
24
    def exec_move_path():
        textmsg("exec_move_path")
        # inject move path
\tsignal_async_progress(0)
\tmovel(p[0.1,-0.2,0.3,0,3.14159,0],a=1.2,v=0.25,r=0)
\tsignal_async_progress(1)
\tmovej([1.5,-1.9,1.9,-1.57,-1.57,1e-05],a=1.4,v=1.05,r=0)
    end
    while True:
    end
end
"""


def test_offsets_come_from_the_line_after_the_marker_and_path_waypoints_are_read():
    program = parse_program(SCRIPT)
    assert program.name == "rtde_control"
    assert (program.int_offset, program.float_offset) == (24, 24)
    assert [(e.kind, e.progress) for e in program.path] == [("movel", 0), ("movej", 1)]
    assert program.path[0].target == (0.1, -0.2, 0.3, 0.0, 3.14159, 0.0)
    assert (program.path[0].speed, program.path[0].accel) == (0.25, 1.2)
    assert program.path[1].target[5] == 1e-05


def test_programs_split_on_a_column_zero_end_across_chunks():
    programs, rest = split_programs(SCRIPT[:100])
    assert programs == [] and rest == SCRIPT[:100]
    programs, rest = split_programs(rest + SCRIPT[100:] + "def next():\n")
    assert programs == [SCRIPT] and rest == "def next():\n"
