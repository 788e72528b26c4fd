"""Tick exported BehaviorTree.CPP v4 trees with the real BehaviorTree.CPP (behaviortreepy).

Usage: run_btcpp.py CASES.json

CASES.json is a list of {"tree": "<xml>", "patients": {"name": [seconds, ...], ...}}: a tree
and scripted patients, each the seconds of the activities it does in turn (it picks while it
has some left, then stops). For each case and patient the tree is loaded afresh, its custom
nodes registered as simple actions driven by the script (they write the session variables the
tree's ScriptConditions read, as the agent's interpreter keeps them), and ticked until it ends.
Prints a list, per case, of {"name": {"status": "SUCCESS", "visited": [ids]}}: the graph node
ids (the actions' `name`s) in the order the tree ticked them.
"""
import json
import sys

import behaviortreepy as bt

CUSTOM_ACTIONS = [
    "Greet",
    "PresentAdvice",
    "ChooseActivity",
    "PerformActivity",
    "BreakPrompt",
    "Farewell",
    "End",
]


def run(xml, script):
    visited = []
    seconds = list(script)
    # Whether the last choice picked an option not yet performed (the interpreter's `chosen`).
    chosen = [False]
    factory = bt.BehaviorTreeFactory()

    def action(kind):
        def tick(node):
            visited.append(node.name())
            bb = node.config().blackboard
            if kind == "ChooseActivity":
                pick = bool(seconds)
                bb.set_bool("patient_stopped", not pick)
                chosen[0] = pick
                if pick:
                    bb.set_string("option", "scripted")
            elif kind == "PerformActivity":
                # As the interpreter: the option chosen, else (unless the patient stopped) the
                # robot's best one; a patient out of script performs it for 0 s.
                if chosen[0] or not bb.get_bool("patient_stopped"):
                    chosen[0] = False
                    s = seconds.pop(0) if seconds else 0.0
                    bb.set_double("elapsed_s", bb.get_double("elapsed_s") + s)
                    bb.set_int("activities_done", bb.get_int("activities_done") + 1)
            elif kind == "BreakPrompt":
                bb.set_bool("break_taken", True)
            return bt.NodeStatus.SUCCESS

        return tick

    for kind in CUSTOM_ACTIONS:
        factory.register_simple_action(kind, action(kind))
    factory.register_behavior_tree_from_text(xml)
    tree = factory.create_tree("RobotaSession")
    status = tree.tick_while_running(0)
    return {"status": str(status).split(".")[-1], "visited": visited}


def main(cases_path):
    with open(cases_path, encoding="utf-8") as f:
        cases = json.load(f)
    print(json.dumps([
        {name: run(case["tree"], script) for name, script in case["patients"].items()}
        for case in cases
    ]))


if __name__ == "__main__":
    main(sys.argv[1])
